"""NormVectorWrapper: the batched monitor agrees with one NormWrapper per sub-environment."""

from __future__ import annotations

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

from gymnasium.vector import AutoresetMode, SyncVectorEnv

from normrl.adapters.norm_wrapper import LabelingError, NormVectorWrapper, NormWrapper

from .toy import Corridor, label, setting_parts

N_ENVS = 3


def batch_label(obs, actions, infos, env):
    return [label(obs[i], actions[i], {}, env) for i in range(len(obs))]


def vector(mode: AutoresetMode, **kwargs) -> NormVectorWrapper:
    envs = SyncVectorEnv([lambda: Corridor(max_steps=12) for _ in range(N_ENVS)],
                         autoreset_mode=mode)
    return NormVectorWrapper(envs, *setting_parts(), labeling=batch_label, **kwargs)


@pytest.mark.parametrize("mode, kwargs", [
    (AutoresetMode.NEXT_STEP, {"reward": "none"}),
    (AutoresetMode.NEXT_STEP, {"reward": "transitions", "terminate_on_adherence": False}),
    (AutoresetMode.DISABLED, {"reward": "restart_after_violation", "observe_norms": True}),
])
def test_vector_wrapper_equals_single_wrappers(mode, kwargs):
    vec = vector(mode, **kwargs)
    singles = [NormWrapper(Corridor(max_steps=12), *setting_parts(), labeling=label, **kwargs)
               for _ in range(N_ENVS)]
    obs, info = vec.reset(seed=5)
    for i, env in enumerate(singles):
        single_obs, single_info = env.reset(seed=5 + i)
        np.testing.assert_array_equal(obs[i], single_obs)
    rng = np.random.default_rng(0)
    restarting = np.zeros(N_ENVS, bool)
    ends = 0
    for _ in range(60):
        actions = rng.integers(4, size=N_ENVS)
        obs, reward, terminated, truncated, info = vec.step(actions)
        for i, env in enumerate(singles):
            if restarting[i]:  # NEXT_STEP: the vector env resets this one now
                single_obs, single_info = env.reset()
                single_reward, single_done = 0.0, (False, False)
            else:
                single_obs, single_reward, *single_done, single_info = env.step(int(actions[i]))
            np.testing.assert_array_equal(obs[i], single_obs)
            np.testing.assert_array_equal(info["ns"][i], single_info["ns"])
            assert reward[i] == pytest.approx(single_reward, abs=1e-6)
            assert (terminated[i], truncated[i]) == tuple(single_done)
        done = terminated | truncated
        ends += done.sum()
        if mode == AutoresetMode.NEXT_STEP:
            restarting = done
        elif done.any():
            obs, info = vec.reset(options={"reset_mask": done})
            for i in np.flatnonzero(done):
                single_obs, _ = singles[i].reset()
                np.testing.assert_array_equal(obs[i], single_obs)
                assert info["ns"][i].tolist() == [0, 0, 0]
    assert ends >= 3


def test_vector_wrapper_refusals():
    with pytest.raises(ValueError, match="AutoresetMode.DISABLED"):
        vector(AutoresetMode.NEXT_STEP, reward="adherence")
    with pytest.raises(ValueError, match="SAME_STEP"):
        vector(AutoresetMode.SAME_STEP, reward="none")
    vec = NormVectorWrapper(SyncVectorEnv([Corridor] * 2), *setting_parts(), reward="none",
                            labeling=lambda obs, actions, infos, env: [{"active": [["robby", "x"]]}] * 2)
    vec.reset(seed=0)
    with pytest.raises(LabelingError, match=r"unknown behavior \"x\""):
        vec.step(np.zeros(2, int))
