"""A corridor where the agent must walk right to the end and 'pay' there: small enough that
PPO learns it in seconds, and a random policy rarely does."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from normrl.envs.base import Environment, norm_info

LENGTH = 6


class State(NamedTuple):
    position: jax.Array
    time: jax.Array


class Corridor(Environment):
    name = "Corridor"
    num_norms = 1

    def default_params(self):
        return jnp.int32(30)  # time limit

    @property
    def observation_size(self) -> int:
        return LENGTH + 1

    @property
    def num_actions(self) -> int:
        return 3  # left, right, pay

    @property
    def action_names(self):
        return ("left", "right", "pay")

    def observe(self, state):
        return jnp.concatenate([jax.nn.one_hot(state.position, LENGTH), state.time[None] / 30.0])

    def reset(self, key, params):
        state = State(jnp.int32(0), jnp.float32(0))
        return self.observe(state), state

    def step(self, key, state, action, params):
        position = jnp.clip(state.position + jnp.where(action == 1, 1, 0) - jnp.where(action == 0, 1, 0),
                            0, LENGTH - 1)
        paid = (action == 2) & (state.position == LENGTH - 1)
        state = State(position, state.time + 1)
        ns = jnp.where(paid, 1, 0).astype(jnp.int8)[None]
        reward = jnp.where(paid, 1.0, 0.0) - 1e-2
        terminated = paid
        truncated = state.time >= params
        return self.observe(state), state, reward, terminated, truncated, norm_info(ns, ns > 0)
