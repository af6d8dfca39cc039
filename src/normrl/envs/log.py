"""Episode statistics as an environment wrapper, as PureJaxRL's ``LogWrapper``.

The wrapped step adds to ``info``

* ``returned_episode`` bool: the episode ended at this step (terminated or truncated),
* ``episode_return`` float32 (float32[A] with an agent axis): the episode's return so far,
* ``episode_length`` int32: its steps so far,

so a trainer counts the episodes that ended without keeping sums of its own. Whatever else the
inner ``info`` holds (the norm wrapper's ``ns``, ``adheres``, ...) passes through.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from normrl.functional.base import Environment, Wrapper


class LogState(NamedTuple):
    inner: Any  # the wrapped environment's state
    episode_return: jax.Array  # float32 (or float32[A]): this episode's return so far
    episode_length: jax.Array  # int32


class LogWrapper(Wrapper):
    """``env`` with its episodes' return and length in ``info`` (module docstring)."""

    def _reward_shape(self) -> tuple[int, ...]:
        agents = int(getattr(self.env, "num_agents", 1))
        return (agents,) if agents > 1 else ()

    def reset(self, key, params):
        obs, inner = self.env.reset(key, params)
        return obs, LogState(inner, jnp.zeros(self._reward_shape(), jnp.float32), jnp.int32(0))

    def step(self, key, state: LogState, action, params):
        obs, inner, reward, terminated, truncated, info = self.env.step(key, state.inner, action,
                                                                        params)
        episode_return = state.episode_return + jnp.reshape(reward, jnp.shape(
            state.episode_return)).astype(jnp.float32)
        episode_length = state.episode_length + 1
        info = dict(info, returned_episode=terminated | truncated, episode_return=episode_return,
                    episode_length=episode_length)
        return (obs, LogState(inner, episode_return, episode_length), reward, terminated,
                truncated, info)

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__") or name == "env":
            raise AttributeError(name)
        return getattr(self.env, name)


def logged(env: Environment) -> LogWrapper:
    """``env`` inside a :class:`LogWrapper`, once."""
    return env if isinstance(env, LogWrapper) else LogWrapper(env)
