"""gymnax and Jumanji environments as the norm wrapper's inner environment.

normrl imports neither library: the adapters only call their methods (``pip install -e
".[jax-envs]"`` brings the versions the tests run against).

gymnax's own ``env.step`` resets a finished episode inside the call, so its ``next_state``
at the last step is already the next episode's first: a labeling function would read the
wrong state there. :func:`from_gymnax` exposes the episode's own ``step_env`` and
``reset_env`` instead, with the time limit that gymnax's ``step`` applies
(``is_truncated``, gymnax 1.1) as ``truncated``; the norm wrapper's auto-reset then starts
fresh episodes, monitor included. Jumanji's ``reset(key) -> (state, timestep)`` /
``step(state, action)`` API becomes the 6-tuple protocol in :func:`from_jumanji`
(``timestep.last()`` ends an episode: a discount of 0 is terminated, otherwise truncated).

Both give a flat float32 observation (gymnax's Catch is a grid, Jumanji's observations are
named tuples): pass ``observe`` to choose another.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp


def flatten(observation: Any) -> jax.Array:
    """Every leaf of an observation pytree, raveled and joined, as float32."""
    return jnp.concatenate([jnp.ravel(jnp.asarray(leaf, jnp.float32))
                            for leaf in jax.tree_util.tree_leaves(observation)])


class _Adapter:
    default_params: Any = None
    observe: Any

    @property
    def observation_size(self) -> int:
        obs = jax.eval_shape(lambda key: self.reset(key, self.default_params)[0],
                             jax.random.key(0))
        return int(obs.shape[-1])


class FromGymnax(_Adapter):
    """A gymnax environment's ``reset_env``/``step_env`` (no inner auto-reset)."""

    def __init__(self, env: Any, params: Any = None, observe=None):
        self.env = env
        self.default_params = env.default_params if params is None else params
        self.observe = observe or flatten
        self.name = getattr(env, "name", type(env).__name__)
        self._truncates = callable(getattr(env, "is_truncated", None))

    def reset(self, key, params):
        obs, state = self.env.reset_env(key, params)
        return self.observe(obs), state

    def step(self, key, state, action, params):
        obs, state, reward, done, info = self.env.step_env(key, state, action, params)
        terminated = jnp.asarray(done, bool)
        obs, reward = self.observe(obs), jnp.asarray(reward, jnp.float32)
        if not self._truncates:  # gymnax < 1.1: step_env's done holds the time limit
            return obs, state, reward, terminated, info
        truncated = jnp.asarray(self.env.is_truncated(state, params), bool) & ~terminated
        return obs, state, reward, terminated, truncated, info

    @property
    def num_actions(self) -> int:
        return int(self.env.num_actions)


class FromJumanji(_Adapter):
    """A Jumanji environment as ``reset(key, params)`` / 6-tuple ``step``; its state is the
    pair ``(state, timestep)`` and its params are unused (None)."""

    def __init__(self, env: Any, observe=None):
        self.env = env
        self.observe = observe or flatten
        self.name = type(env).__name__

    def reset(self, key, params):
        state, timestep = self.env.reset(key)
        return self.observe(timestep.observation), (state, timestep)

    def step(self, key, state, action, params):
        state, timestep = self.env.step(state[0], action)
        last = timestep.last()
        terminated = last & (timestep.discount == 0)
        return (self.observe(timestep.observation), (state, timestep),
                jnp.asarray(timestep.reward, jnp.float32), terminated, last & ~terminated, {})

    @property
    def num_actions(self) -> int:
        return int(self.env.action_spec.num_values)


def from_gymnax(env: Any, params: Any = None, observe=None) -> FromGymnax:
    """``env`` (a gymnax environment; ``params`` default: its ``default_params``) in the
    functional protocol, observations through ``observe`` (default: :func:`flatten`)."""
    return FromGymnax(env, params, observe)


def from_jumanji(env: Any, observe=None) -> FromJumanji:
    """``env`` (a Jumanji environment) in the functional protocol; ``observe`` maps its
    ``timestep.observation`` to the agent's (default: :func:`flatten`)."""
    return FromJumanji(env, observe)
