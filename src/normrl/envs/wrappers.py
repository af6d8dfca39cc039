"""Functional wrappers of normrl environments, named ``<Transform><Target>`` as Gymnasium's.

:class:`FrameStackObservation` gives the policy the last ``stack`` observations instead of one
(a memoryless policy on a ray sensor sees the same picture in different places, and a stack
of frames tells some of them apart). :class:`EgocentricObservation` takes the absolute
heading out of the observation (a policy cannot learn "leave upwards", which holds in one map
and not in another). Everything else (the institution, the monitor, the planner, the viewer)
is the wrapped environment's.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from normrl.envs import views
from normrl.functional.base import Environment, Wrapper


class ObservationWrapper(Wrapper):
    """A wrapper that changes only the observation: planning, rendering and every attribute
    it does not set itself (institution, domain, monitor, num_norms, num_agents, ...) are the
    wrapped environment's."""

    OWN: tuple[str, ...] = ("env",)

    def plan(self, params, state):
        return self.unwrapped.plan(params, self.unwrapped_state(state))

    def render(self, state, extra: tuple[str, ...] = ()):
        return self.unwrapped.render(self.unwrapped_state(state), extra)

    def __getattr__(self, name: str) -> Any:
        if name in self.OWN:
            raise AttributeError(name)
        return getattr(self.env, name)


class StackedState(NamedTuple):
    inner: Any  # the wrapped environment's state
    frames: jax.Array  # float32[stack, ..., D]: the last observations, oldest first


class FrameStackObservation(ObservationWrapper):
    """Observations ``[..., stack * D]``: the last ``stack`` frames of the wrapped environment,
    oldest first, concatenated per agent. A new episode starts with its first frame repeated."""

    OWN = ("env", "stack")

    def __init__(self, env: Environment, stack: int):
        if stack < 1:
            raise ValueError(f"stack must be at least 1, got {stack}")
        super().__init__(env)
        self.stack = stack
        self.name = f"{env.name}, {stack} frames"

    def _flat(self, frames: jax.Array) -> jax.Array:
        per_agent = jnp.moveaxis(frames, 0, -2)  # [..., stack, D]
        return per_agent.reshape(per_agent.shape[:-2] + (-1,))

    def reset(self, key, params):
        obs, inner = self.env.reset(key, params)
        frames = jnp.broadcast_to(obs, (self.stack,) + obs.shape)
        return self._flat(frames), StackedState(inner, frames)

    def step(self, key, state: StackedState, action, params):
        obs, inner, reward, terminated, truncated, info = self.env.step(key, state.inner, action,
                                                                        params)
        frames = jnp.concatenate([state.frames[1:], obs[None]])
        return self._flat(frames), StackedState(inner, frames), reward, terminated, truncated, info

    @property
    def observation_size(self) -> int:
        return self.stack * self.env.observation_size



class EgocentricState(NamedTuple):
    inner: Any  # the wrapped environment's state


class EgocentricObservation(ObservationWrapper):
    """The observation in the agent's own frame: the heading's (sin, cos) are 0, and the last
    move (dy, dx) is given as (forward, right) along the heading. The rays already point
    around the heading, so nothing else tells the agent which way is north."""

    OWN = ("env", "heading_at")

    def __init__(self, env: Environment):
        super().__init__(env)
        world = env.unwrapped
        tags = views.num_tags(world.view, len(world.domain.objects), world.num_arts)
        self.heading_at = world.NUM_RAYS * (tags + 2)  # (sin, cos, dy, dx) start here
        self.name = f"{env.name}, egocentric"

    def _own_frame(self, obs: jax.Array) -> jax.Array:
        at = self.heading_at
        sin, cos, dy, dx = (obs[..., at + i] for i in range(4))
        # DIRECTIONS: heading h points at (dy, dx) = (-cos, sin) of h * 45 degrees
        forward, right = dx * sin - dy * cos, dy * sin + dx * cos
        zero = jnp.zeros_like(sin)
        return obs.at[..., at:at + 4].set(jnp.stack([zero, zero, forward, right], -1))

    def reset(self, key, params):
        obs, inner = self.env.reset(key, params)
        return self._own_frame(obs), EgocentricState(inner)

    def step(self, key, state: EgocentricState, action, params):
        obs, inner, reward, terminated, truncated, info = self.env.step(key, state.inner, action,
                                                                        params)
        return self._own_frame(obs), EgocentricState(inner), reward, terminated, truncated, info

