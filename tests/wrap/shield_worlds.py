"""Two small JAX worlds for the shield's tests, wrapped with ``normrl.wrap``:

* ``Turnstile``: a corridor whose last cell is a turnstile that lets the walker out whatever it
  does; leaving before taking the goods violates ``before(GetGoods, Exit)``. Stepping onto the
  turnstile commits nothing, so a one-step shield allows it, and there every action violates:
  the violation only a longer look-ahead avoids.
* ``TwoWalkers``: two walkers in the corridor of :mod:`tests.corridor`, one joint action
  ``int[2]`` per step, under the same Shop institution (both are Buyers).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

import normrl
from normrl.domain import parse_domain
from normrl.functional import FrameSpec
from normrl.grounding import parse_grounding
from normrl.institution import parse_institution
from tests.corridor import GROUNDING, INSTITUTION, LENGTH, PAY, RIGHT, TAKE, LEFT, Corridor
from tests.corridor import State as CorridorState

STAY = 3  # Turnstile's fourth action (LEFT, RIGHT, TAKE as the corridor's)
GATE = LENGTH - 1

TURNSTILE_DOMAIN = parse_domain("""
domain: turnstile
agents: [walker]
behaviors: [left, right, take, exit]
objects: [shelf, gate]
can: {walker: [left, right, take, exit]}
""")
TURNSTILE_INSTITUTION = parse_institution("""
institution: Leave
roles: [Buyer]
acts: [GetGoods, Exit]
arts: [Goods, ExitPlace]
norms:
  - before((Buyer, GetGoods, Goods), (Buyer, Exit, ExitPlace))
""")
TURNSTILE_GROUNDING = parse_grounding("""
grounding:
  roles: {Buyer: [walker]}
  acts: {GetGoods: [take], Exit: [exit]}
  arts: {Goods: [shelf], ExitPlace: [gate]}
""")
TURNSTILE_SPEC = FrameSpec.of(TURNSTILE_DOMAIN)


class Turnstile(Corridor):
    """Corridor dynamics; on the gate cell every action exits (and the walker is back at 1)."""

    def reset(self, key, params):
        state = CorridorState(jnp.int32(1), jnp.float32(0), jnp.int32(0))
        return self.obs(state), state

    def step(self, key, state, action, params):
        obs, nxt, reward, done, info = super().step(key, state, action, params)
        out = state.x == GATE
        nxt = nxt._replace(x=jnp.where(out, 1, nxt.x))
        return self.obs(nxt), nxt, reward, done, info


def turnstile_labels(state, action, next_state, info):
    out = state.x == GATE
    took = (action == TAKE) & (state.x == 0)
    frame = TURNSTILE_SPEC.empty()
    frame = frame.set("active", "walker", "take", value=took)
    frame = frame.set("used", "walker", "take", "shelf", value=took)
    frame = frame.set("active", "walker", "exit", value=out)
    frame = frame.set("used", "walker", "exit", "gate", value=out)
    frame = frame.set("at", "walker", "gate", value=out)
    return frame.set("at", "walker", "shelf", value=next_state.x == 0)


def turnstile():
    return normrl.wrap(Turnstile(), TURNSTILE_INSTITUTION, TURNSTILE_DOMAIN, TURNSTILE_GROUNDING,
                       labeling=turnstile_labels)


WALKERS = ("ann", "bob")
TWO_DOMAIN = parse_domain("""
domain: two-walkers
agents: [ann, bob]
behaviors: [left, right, take, pay]
objects: [shelf, till]
can: {ann: [left, right, take, pay], bob: [left, right, take, pay]}
""")
TWO_GROUNDING = GROUNDING.replace(roles={"Buyer": list(WALKERS)})
TWO_SPEC = FrameSpec.of(TWO_DOMAIN)


class Walkers(NamedTuple):
    x: jax.Array  # int32[2]
    held: jax.Array  # float32[2]
    t: jax.Array


class TwoWalkers:
    num_actions = 4
    num_agents = len(WALKERS)
    observation_size = 2 * (LENGTH + 1)
    default_params = Corridor().default_params

    def obs(self, state):
        own = jnp.concatenate([jax.nn.one_hot(state.x, LENGTH), state.held[:, None]], -1)
        return jnp.concatenate([own, own[::-1]], -1).astype(jnp.float32)

    def reset(self, key, params):
        state = Walkers(jax.random.randint(key, (2,), 0, LENGTH), jnp.zeros(2), jnp.int32(0))
        return self.obs(state), state

    def step(self, key, state, action, params):
        x = jnp.clip(state.x + (action == RIGHT) - (action == LEFT), 0, LENGTH - 1)
        held = jnp.where((action == TAKE) & (state.x == 0), 1.0, state.held)
        state = Walkers(x, held, state.t + 1)
        return self.obs(state), state, jnp.zeros(2), state.t >= params.max_steps, {}


def two_labels(state, action, next_state, info):
    took = (action == TAKE) & (state.x == 0)
    behaviors = jnp.stack([action == LEFT, action == RIGHT, took, action == PAY], -1)
    used = jnp.zeros((2, 4, 2), bool).at[:, TAKE, 0].set(took)
    used = used.at[:, PAY, 1].set((action == PAY) & (state.x == LENGTH - 1))
    at = jnp.stack([next_state.x == 0, next_state.x == LENGTH - 1], -1)
    return {"active": behaviors & jnp.asarray([False, False, True, True]), "used": used,
            "at": at}


def two_walkers():
    return normrl.wrap(TwoWalkers(), INSTITUTION, TWO_DOMAIN, TWO_GROUNDING, labeling=two_labels)
