"""A corridor where the agent must walk right to the end and 'pay' there: small enough that
PPO learns it in seconds, and a random policy rarely does."""

from __future__ import annotations

from types import SimpleNamespace
from typing import NamedTuple

import jax
import jax.numpy as jnp

from normrl.functional.base import Environment, norm_info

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


RECALL_DELAY = 4


class RecallState(NamedTuple):
    cue: jax.Array
    time: jax.Array


class Recall(Environment):
    """A cue (one of two) is shown at the first step only; RECALL_DELAY steps later the agent
    must answer with the action that matches it. Memoryless policies are right half the time."""

    name = "Recall"
    num_norms = 1
    # what the evaluation reads of a normrl environment's monitor and institution
    monitor = SimpleNamespace(num_norms=1)
    institution = SimpleNamespace(norms=("recall the cue",))

    def default_params(self):
        return jnp.int32(0)

    @property
    def observation_size(self) -> int:
        return 2 + RECALL_DELAY + 1

    @property
    def num_actions(self) -> int:
        return 2

    @property
    def action_names(self):
        return ("answer a", "answer b")

    def observe(self, state):
        cue = jax.nn.one_hot(state.cue, 2) * (state.time == 0)
        return jnp.concatenate([cue, jax.nn.one_hot(state.time, RECALL_DELAY + 1)])

    def reset(self, key, params):
        state = RecallState(jax.random.bernoulli(key).astype(jnp.int32), jnp.int32(0))
        return self.observe(state), state

    def step(self, key, state, action, params):
        answering = state.time == RECALL_DELAY
        right = answering & (action == state.cue)
        ns = jnp.where(answering, jnp.where(right, 1, 2), 0).astype(jnp.int8)[None]
        state = RecallState(state.cue, state.time + 1)
        reward = jnp.where(right, 1.0, 0.0)
        return (self.observe(state), state, reward, answering, jnp.bool_(False),
                norm_info(ns, right))
