"""The gymnax and Jumanji adapters, on stand-ins that follow those libraries' APIs (neither
library is a dependency): gymnax's ``reset_env``/``step_env`` and Jumanji's ``TimeStep``."""

from __future__ import annotations

from types import SimpleNamespace
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

import normrl
from normrl.functional.gymnax import from_gymnax, from_jumanji
from tests.corridor import (DOMAIN, GROUNDING, INSTITUTION, LEFT, LENGTH, PAY, RIGHT, TAKE,
                            Corridor, labels)

KEY = jax.random.key(0)
ADHERENT = [LEFT] * LENGTH + [TAKE] + [RIGHT] * LENGTH + [PAY]


class GymnaxCorridor(Corridor):
    """gymnax's environment API: ``step`` auto-resets, ``step_env`` does not."""

    def reset_env(self, key, params):
        return super().reset(key, params)

    def step_env(self, key, state, action, params):
        return super().step(key, state, action, params)

    def observation_space(self, params):
        return SimpleNamespace(shape=(self.observation_size,))

    def step(self, key, state, action, params):
        obs, state, reward, done, info = self.step_env(key, state, action, params)
        fresh_obs, fresh = self.reset_env(key, params)
        pick = lambda a, b: jnp.where(done, a, b)
        return pick(fresh_obs, obs), jax.tree.map(pick, fresh, state), reward, done, info


def test_gymnax_episodes_are_labelled_on_their_own_last_state():
    inner = from_gymnax(GymnaxCorridor())
    assert inner.observation_size == Corridor.observation_size and inner.num_actions == 4
    env = normrl.wrap(inner, INSTITUTION, DOMAIN, GROUNDING, labeling=labels)
    params = env.make_params()
    _, state = env.reset(KEY, params)
    for action in ADHERENT:
        obs, state, reward, terminated, truncated, info = env.step(KEY, state, action, params)
    assert bool(info["adheres"]) and bool(terminated) and int(state.x) == LENGTH - 1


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
