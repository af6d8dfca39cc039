"""The Gymnasium adapter: env_checker on every registered environment, the vector env."""

from __future__ import annotations

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env

from normrl.adapters.gymnasium import GymnasiumEnv, GymnasiumVectorEnv, register_envs
from normrl.envs.registry import ENV_IDS


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_check_env(env_id):
    register_envs()
    env = gymnasium.make(f"normrl/{env_id}", render_mode="rgb_array").unwrapped
    check_env(env, skip_render_check=False)
    obs, info = env.reset(seed=1)
    assert env.observation_space.contains(obs)
    assert set(info) == {"ns", "cost", "adheres"}
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8


def test_seeding_is_reproducible():
    env = GymnasiumEnv("Store3-v0", view="abstract")
    a, _ = env.reset(seed=5)
    b, _ = env.reset(seed=5)
    np.testing.assert_array_equal(a, b)
    _obs, reward, _terminated, _truncated, info = env.step(env.action_space.sample())
    assert isinstance(reward, float) and info["ns"].shape == (3,)


def test_vector_env_steps_a_batch():
    register_envs()
    # the shapes of test_store's batch test, so the compiled batch step is shared
    vec = gymnasium.make_vec("normrl/Store3-v0", num_envs=8, vectorization_mode="vector_entry_point",
                             max_steps=3, reset_ratio=4)
    assert isinstance(vec.unwrapped, GymnasiumVectorEnv)
    obs, info = vec.reset(seed=0)
    assert obs.shape == (8, vec.unwrapped.env.observation_size) and info["ns"].shape == (8, 3)
    for _ in range(3):
        obs, _reward, _terminated, truncated, info = vec.step(np.full(8, 4))
    assert truncated.all() and info["final_obs"].shape == obs.shape
    assert vec.observation_space.contains(obs.astype(np.float32))


def test_registration_does_not_pull_in_jax():
    """``import normrl`` leaves gymnasium unimported, and the ids are there once it is."""
    import subprocess
    import sys

    code = ("import sys, normrl, normrl.envs; lazy = 'gymnasium' not in sys.modules;"
            " import gymnasium; gymnasium.spec('normrl/FactoryYard-v0');"
            " print(lazy, 'jax' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "True False"
