"""A third-party JAX environment for the wrapper's bench: gymnax's own CartPole-v1 (through
:func:`normrl.functional.gymnax.from_gymnax`, with the ``jax-envs`` extra) or, without gymnax,
a plain cart-pole with gymnax's protocol and classic-control dynamics (no normrl base class);
and a 3-norm institution for it.

The norms are on when the cart may push: it pushes left somewhere on the right half
(``mustUse``), it pushes right in the centre at some step (``mustAt``), and it has pushed left
on the right half before it pushes right in the centre (``before``).
"""

from __future__ import annotations

from importlib.metadata import version
from typing import NamedTuple

import jax
import jax.numpy as jnp

from normrl.domain import parse_domain
from normrl.functional.core import wrap
from normrl.functional.gymnax import from_gymnax
from normrl.grounding import parse_grounding
from normrl.institution import parse_institution

INSTITUTION = """
institution: Steady
roles: [Pilot]
acts: [Back, Return]
arts: [FarSide, Middle]
norms:
  - mustUse(Pilot, Back, FarSide)
  - mustAt(Pilot, Return, Middle)
  - before((Pilot, Back, FarSide), (Pilot, Return, Middle))
"""
DOMAIN = """
domain: cart-pole
agents: [cart]
behaviors: [push_left, push_right]
objects: [left_half, right_half, centre]
can: {cart: [push_left, push_right]}
"""
GROUNDING = """
grounding:
  roles: {Pilot: [cart]}
  acts: {Back: [push_left], Return: [push_right]}
  arts: {FarSide: [right_half], Middle: [centre]}
"""
CENTRE = 0.5  # |x| below this is the centre


class CartPoleState(NamedTuple):
    x: jax.Array
    x_dot: jax.Array
    theta: jax.Array
    theta_dot: jax.Array
    time: jax.Array


class CartPoleParams(NamedTuple):
    gravity: float = 9.8
    masscart: float = 1.0
    masspole: float = 0.1
    length: float = 0.5
    force_mag: float = 10.0
    tau: float = 0.02
    x_threshold: float = 2.4
    theta_threshold: float = 12 * 2 * jnp.pi / 360
    max_steps: int = 500


class CartPole:
    """gymnax's functional protocol: ``reset(key, params)``, 5-tuple ``step``."""

    num_actions = 2
    observation_size = 4
    name = "CartPole"

    @property
    def default_params(self) -> CartPoleParams:
        return CartPoleParams()

    def reset(self, key, params):
        x, x_dot, theta, theta_dot = jax.random.uniform(key, (4,), minval=-0.05, maxval=0.05)
        state = CartPoleState(x, x_dot, theta, theta_dot, jnp.int32(0))
        return self.obs(state), state

    def obs(self, state):
        return jnp.stack([state.x, state.x_dot, state.theta, state.theta_dot])

    def step(self, key, state, action, params):
        force = params.force_mag * action - params.force_mag * (1 - action)
        total_mass = params.masspole + params.masscart
        pole_mass_length = params.masspole * params.length
        cos, sin = jnp.cos(state.theta), jnp.sin(state.theta)
        temp = (force + pole_mass_length * state.theta_dot ** 2 * sin) / total_mass
        theta_acc = (params.gravity * sin - cos * temp) / (
            params.length * (4.0 / 3.0 - params.masspole * cos ** 2 / total_mass))
        x_acc = temp - pole_mass_length * theta_acc * cos / total_mass
        state = CartPoleState(state.x + params.tau * state.x_dot,
                              state.x_dot + params.tau * x_acc,
                              state.theta + params.tau * state.theta_dot,
                              state.theta_dot + params.tau * theta_acc, state.time + 1)
        fallen = (jnp.abs(state.x) > params.x_threshold) | (
            jnp.abs(state.theta) > params.theta_threshold)
        done = fallen | (state.time >= params.max_steps)
        return self.obs(state), state, jnp.float32(1.0) - fallen, done, {}


def labels(state, action, next_state, info):
    """Which push the cart made and where it was when it made it."""
    left, right = action == 0, action == 1
    where = jnp.stack([state.x < -CENTRE, state.x > CENTRE, jnp.abs(state.x) <= CENTRE])
    active = jnp.stack([left, right])[None]
    return {"active": active, "used": (active[0, :, None] & where[None, :])[None],
            "at": where[None]}


def third_party():
    """``(name, env)``: gymnax's CartPole-v1 where gymnax is installed, else :class:`CartPole`."""
    try:
        import gymnax  # lazy: keeps the jax-envs extra optional
    except ImportError:
        return "CartPole (plain JAX, gymnax protocol)", CartPole()
    return f"gymnax {version('gymnax')} CartPole-v1", from_gymnax(*gymnax.make("CartPole-v1"))


def wrapped(reward: str = "adherence"):
    """``(name, raw env, raw params, wrapped env, wrapped params)``: the same environment
    object inside the wrapper as alone."""
    name, raw = third_party()
    env = wrap(raw, parse_institution(INSTITUTION), parse_domain(DOMAIN),
               parse_grounding(GROUNDING), labeling=labels, reward=reward)
    return name, raw, raw.default_params, env, env.make_params()
