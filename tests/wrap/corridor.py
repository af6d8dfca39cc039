"""A plain JAX environment (no normrl base class, gymnax's 5-tuple step) and a setting for it:
a corridor of cells 0..L-1, a shelf at one end and a till at the other."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from normrl.domain import parse_domain
from normrl.functional import FrameSpec
from normrl.grounding import parse_grounding
from normrl.institution import parse_institution

LENGTH = 5
LEFT, RIGHT, TAKE, PAY = range(4)

DOMAIN = parse_domain("""
domain: corridor
agents: [walker]
behaviors: [left, right, take, pay]
objects: [shelf, till]
can: {walker: [left, right, take, pay]}
classes: {has: [agent, object]}
""")
INSTITUTION = parse_institution("""
institution: Shop
roles: [Buyer]
acts: [GetGoods, Pay]
arts: [Goods, PayPlace]
norms:
  - mustUse(Buyer, GetGoods, Goods)
  - mustAt(Buyer, Pay, PayPlace)
  - before((Buyer, GetGoods, Goods), (Buyer, Pay, PayPlace))
""")
GROUNDING = parse_grounding("""
grounding:
  roles: {Buyer: [walker]}
  acts: {GetGoods: [take], Pay: [pay]}
  arts: {Goods: [shelf], PayPlace: [till]}
""")
SPEC = FrameSpec.of(DOMAIN)


class State(NamedTuple):
    x: jax.Array
    held: jax.Array
    t: jax.Array


class Params(NamedTuple):
    max_steps: jax.Array


class Corridor:
    """gymnax-style: ``reset(key, params)``, ``step(...) -> (obs, state, reward, done, info)``."""

    num_actions = 4
    observation_size = LENGTH + 1

    @property
    def default_params(self):
        return Params(jnp.int32(20))

    def obs(self, state):
        return jnp.concatenate([jax.nn.one_hot(state.x, LENGTH), state.held[None]]).astype(
            jnp.float32)

    def reset(self, key, params):
        state = State(jax.random.randint(key, (), 0, LENGTH), jnp.float32(0), jnp.int32(0))
        return self.obs(state), state

    def step(self, key, state, action, params):
        x = jnp.clip(state.x + (action == RIGHT) - (action == LEFT), 0, LENGTH - 1)
        held = jnp.where((action == TAKE) & (state.x == 0), 1.0, state.held)
        state = State(x, held, state.t + 1)
        return self.obs(state), state, jnp.float32(0), state.t >= params.max_steps, {}


def labels(state, action, next_state, info):
    """Typed-frame labels by name: take works at the shelf, pay anywhere; at the ends."""
    frame = SPEC.empty()
    frame = frame.set("active", "walker", "take", value=(action == TAKE) & (state.x == 0))
    frame = frame.set("used", "walker", "take", "shelf", value=(action == TAKE) & (state.x == 0))
    frame = frame.set("active", "walker", "pay", value=action == PAY)
    frame = frame.set("used", "walker", "pay", "till",
                      value=(action == PAY) & (state.x == LENGTH - 1))
    frame = frame.set("at", "walker", "shelf", value=next_state.x == 0)
    frame = frame.set("at", "walker", "till", value=next_state.x == LENGTH - 1)
    return frame.set("has", "walker", "shelf", value=next_state.held > 0)


def dict_labels(state, action, next_state, info):
    """The same labels as a plain mapping of class -> bool array."""
    frame = labels(state, action, next_state, info)
    return {cls: frame[cls] for cls in frame}


def make_corridor(reward: str = "adherence", max_steps: int = 20):
    """A ``module:factory`` for ``normrl train --env tests.wrap.corridor:make_corridor``."""
    import normrl

    env = normrl.wrap(Corridor(), INSTITUTION, DOMAIN, GROUNDING, labeling=labels,
                      reward=reward)
    return env, env.make_params(inner=Params(jnp.int32(max_steps)))
