"""Stable-Baselines3 PPO through the adapters, on a tiny budget (skipped without SB3)."""

from __future__ import annotations

import pytest

pytest.importorskip("gymnasium")
pytest.importorskip("torch")
sb3 = pytest.importorskip("stable_baselines3")

from normrl.adapters.norm_wrapper import NormWrapper

from tests.corridor import GymCorridor, label, setting_parts


def ppo(env, steps: int):
    import torch
    from stable_baselines3.common.env_util import make_vec_env

    torch.set_num_threads(1)
    vec = make_vec_env(env, n_envs=2, seed=0)
    model = sb3.PPO("MlpPolicy", vec, n_steps=128, batch_size=64, n_epochs=2, seed=0,
                    policy_kwargs={"net_arch": [32, 32]}, verbose=0)
    return model.learn(total_timesteps=steps)


def test_sb3_env_checker_and_ppo_through_norm_wrapper():
    from stable_baselines3.common.env_checker import check_env

    def make():
        return NormWrapper(GymCorridor(), *setting_parts(), labeling=label,
                           reward="restart_after_violation", observe_norms=True)

    check_env(make(), warn=False)
    model = ppo(make, 1024)
    assert model.num_timesteps >= 1024
    env = make()
    obs, _ = env.reset(seed=0)
    obs, _, _, _, info = env.step(int(model.predict(obs, deterministic=True)[0]))
    assert set(info["ns_letters"]) <= {"n", "f", "v"}


def test_sb3_ppo_on_a_normrl_environment():
    from normrl.adapters.gymnasium import GymnasiumEnv

    model = ppo(lambda: GymnasiumEnv("Store3-v0", institution="store-basic", view="abstract",
                                     reward="restart_after_violation"), 512)
    assert model.num_timesteps >= 512
