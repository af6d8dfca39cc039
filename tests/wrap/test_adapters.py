"""The Jumanji adapter on a stand-in that follows Jumanji's ``TimeStep`` API and ends its
episodes at a time limit (discount 1): the one branch of the adapter that the real Knapsack
(tests/wrap/test_jax_envs.py), whose episodes always terminate, does not reach."""

from __future__ import annotations

from types import SimpleNamespace
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

import normrl
from normrl.functional.gymnax import from_jumanji
from tests.corridor import DOMAIN, GROUNDING, INSTITUTION, LEFT, Corridor, labels

KEY = jax.random.key(0)


class TimeStep(NamedTuple):
    step_type: jax.Array
    reward: jax.Array
    discount: jax.Array
    observation: jax.Array

    def last(self):
        return self.step_type == 2


class JumanjiCorridor:
    """Jumanji's API: ``reset(key) -> (state, timestep)``, ``step(state, action)``."""

    action_spec = SimpleNamespace(num_values=4)

    def __init__(self, limit: int):
        self.inner, self.limit = Corridor(), limit

    def reset(self, key):
        obs, state = self.inner.reset(key, None)
        return state, TimeStep(jnp.int32(0), jnp.float32(0), jnp.float32(1), obs)

    def step(self, state, action):
        obs, state, _, _, _ = self.inner.step(None, state, action, SimpleNamespace(
            max_steps=self.limit))
        last = state.t >= self.limit
        return state, TimeStep(jnp.where(last, 2, 1), jnp.float32(0.5), jnp.float32(1), obs)


def test_jumanji_timesteps_become_the_six_tuple():
    inner = from_jumanji(JumanjiCorridor(limit=3))
    env = normrl.wrap(inner, INSTITUTION, DOMAIN, GROUNDING,
                      labeling=lambda s, a, n, i: labels(s[0], a, n[0], i))
    params = env.make_params()
    _, state = env.jit_reset(KEY, params)
    ends = []
    for _ in range(3):
        _, state, reward, terminated, truncated, _ = env.jit_step(KEY, state, LEFT, params)
        ends.append((bool(terminated), bool(truncated)))
    assert ends == [(False, False)] * 2 + [(False, True)]  # discount 1 at the end: a time limit
    np.testing.assert_allclose(float(reward), 0.5 - 1e-4, rtol=1e-6)
    assert env.num_actions == 4
