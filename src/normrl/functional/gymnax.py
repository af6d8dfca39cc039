"""gymnax and Jumanji environments as the norm wrapper's inner environment, without
depending on either library.

gymnax's own ``env.step`` resets a finished episode inside the call, so its ``next_state``
at the last step is already the next episode's first: a labeling function would read the
wrong state there. :func:`from_gymnax` exposes the episode's own ``step_env`` and
``reset_env`` instead; the norm wrapper's auto-reset then starts fresh episodes, monitor
included. Jumanji's ``reset(key) -> (state, timestep)`` / ``step(state, action)`` API becomes
the 6-tuple protocol in :func:`from_jumanji` (``timestep.last()`` ends an episode: a discount
of 0 is terminated, otherwise truncated).
"""

from __future__ import annotations

from math import prod
from typing import Any

import jax.numpy as jnp


class FromGymnax:
    """A gymnax environment's ``reset_env``/``step_env`` (no inner auto-reset)."""

    def __init__(self, env: Any, params: Any = None):
        self.env = env
        self.default_params = env.default_params if params is None else params
        self.name = getattr(env, "name", type(env).__name__)

    def reset(self, key, params):
        return self.env.reset_env(key, params)

    def step(self, key, state, action, params):
        return self.env.step_env(key, state, action, params)

    @property
    def num_actions(self) -> int:
        return int(self.env.num_actions)

    @property
    def observation_size(self) -> int:
        return int(prod(self.env.observation_space(self.default_params).shape))


class FromJumanji:
    """A Jumanji environment as ``reset(key, params)`` / 6-tuple ``step``; its state is the
    pair ``(state, timestep)`` and its params are unused (None)."""

    default_params = None

    def __init__(self, env: Any, observe=None):
        self.env = env
        self.observe = observe or (lambda timestep: jnp.ravel(timestep.observation))
        self.name = type(env).__name__

    def reset(self, key, params):
        state, timestep = self.env.reset(key)
        return self.observe(timestep), (state, timestep)

    def step(self, key, state, action, params):
        state, timestep = self.env.step(state[0], action)
        last = timestep.last()
        terminated = last & (timestep.discount == 0)
        return (self.observe(timestep), (state, timestep), timestep.reward, terminated,
                last & ~terminated, {})

    @property
    def num_actions(self) -> int:
        return int(self.env.action_spec.num_values)


def from_gymnax(env: Any, params: Any = None) -> FromGymnax:
    return FromGymnax(env, params)


def from_jumanji(env: Any, observe=None) -> FromJumanji:
    return FromJumanji(env, observe)
