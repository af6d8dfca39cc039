"""NormVectorWrapper: the batched monitor agrees with one NormWrapper per sub-environment."""

from __future__ import annotations

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

from gymnasium.vector import AutoresetMode, SyncVectorEnv

from normrl.adapters.norm_vector_wrapper import NormVectorWrapper
from normrl.adapters.norm_wrapper import LabelingError, NormWrapper

from tests.corridor import GymCorridor, label, setting_parts

N_ENVS = 3


def batch_label(obs, actions, infos, env):
    return [label(obs[i], actions[i], {}, env) for i in range(len(obs))]


def vector(mode: AutoresetMode, **kwargs) -> NormVectorWrapper:
    envs = SyncVectorEnv([lambda: GymCorridor(max_steps=12) for _ in range(N_ENVS)],
                         autoreset_mode=mode)
    return NormVectorWrapper(envs, *setting_parts(), labeling=batch_label, **kwargs)


@pytest.mark.parametrize("mode, kwargs", [
    (AutoresetMode.NEXT_STEP, {"reward": "none"}),
    (AutoresetMode.NEXT_STEP, {"reward": "transitions", "terminate_on_adherence": False}),
    (AutoresetMode.DISABLED, {"reward": "restart_after_violation", "observe_norms": True}),
])
@pytest.mark.parametrize("backend, single_backend", [("numpy", "jax"), ("jax", "numpy")])
def test_vector_wrapper_equals_single_wrappers(mode, kwargs, backend, single_backend):
    """Across backends too: the batched NumPy step against jitted single steps, and back."""
    vec = vector(mode, backend=backend, **kwargs)
    singles = [NormWrapper(GymCorridor(max_steps=12), *setting_parts(), labeling=label,
                           backend=single_backend, **kwargs) for _ in range(N_ENVS)]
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
    vec = NormVectorWrapper(SyncVectorEnv([GymCorridor] * 2), *setting_parts(), reward="none",
                            labeling=lambda obs, actions, infos, env: [{"active": [["walker", "x"]]}] * 2)
    vec.reset(seed=0)
    with pytest.raises(LabelingError, match=r"unknown behavior \"x\""):
        vec.step(np.zeros(2, int))


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.DISABLED])
def test_recorded_episodes_verify_to_the_wrappers_states(mode, tmp_path, capsys):
    import json

    from normrl.cli import main
    from normrl.semantics.timeline import read_trajectory

    from .test_norm_wrapper import setting_files

    files = setting_files(tmp_path)
    envs = SyncVectorEnv([lambda: GymCorridor(max_steps=12) for _ in range(N_ENVS)],
                         autoreset_mode=mode)
    vec = NormVectorWrapper(envs, *files, labeling=batch_label, reward="none",
                            record=tmp_path / "env{env}-ep{episode}.jsonl")
    vec.reset(seed=1)
    rng = np.random.default_rng(1)
    states: dict[tuple[int, int], list[list[int]]] = {}
    episode = np.zeros(N_ENVS, int)
    restarting = np.zeros(N_ENVS, bool)
    for _ in range(40):
        _, _, terminated, truncated, info = vec.step(rng.integers(4, size=N_ENVS))
        for i in np.flatnonzero(~restarting):
            states.setdefault((i, episode[i]), []).append(info["ns"][i].tolist())
        done = terminated | truncated
        if mode == AutoresetMode.DISABLED and done.any():
            vec.reset(options={"reset_mask": done})
            restarting = np.zeros(N_ENVS, bool)
        else:
            restarting = done
        episode += done
    vec.close()  # the unfinished episodes are written too
    assert len(states) > N_ENVS
    verdicts = set()
    for (i, ep), seen in states.items():
        path = tmp_path / f"env{i}-ep{ep}.jsonl"
        assert read_trajectory(path, vec.core.domain).steps == len(seen)
        capsys.readouterr()
        main(["verify", *files, str(path), "--json"])
        report = json.loads(capsys.readouterr().out)
        for n, norm in enumerate(report["norms"]):
            assert norm["state"] == "nfv"[seen[-1][n]]
            verdicts.add(norm["state"])
    assert verdicts >= {"v", "f"}


def test_recording_needs_one_file_per_sub_environment(tmp_path):
    envs = SyncVectorEnv([GymCorridor] * 2)
    with pytest.raises(ValueError, match=r"\{env\}"):
        NormVectorWrapper(envs, *setting_parts(), labeling=batch_label, reward="none",
                          record=tmp_path / "ep{episode}.jsonl")


def batch_label_arrays(obs, actions, infos, env):
    """batch_label as one bool array per class for the whole batch (no atom lookup)."""
    from tests.corridor import ACTIONS, PAY, SHELF, TAKE, TILL

    cell, actions = np.argmax(obs, axis=1), np.asarray(actions)
    take, pay = (actions == TAKE) & (cell == SHELF), actions == PAY
    active = np.zeros((len(obs), 1, len(ACTIONS)), bool)
    active[:, 0, TAKE], active[:, 0, PAY] = take, pay
    used = np.zeros((len(obs), 1, len(ACTIONS), 2), bool)  # objects: shelf, till
    used[:, 0, TAKE, 0], used[:, 0, PAY, 1] = take, pay & (cell == TILL)
    at = np.stack([cell == SHELF, cell == TILL], axis=1)[:, None, :]
    return {"active": active, "at": at, "used": used}


@pytest.mark.parametrize("backend", ["numpy", "jax"])
def test_batched_bool_array_labels_equal_atom_labels(backend):
    kwargs = {"reward": "transitions", "terminate_on_adherence": False}
    by_atoms = vector(AutoresetMode.NEXT_STEP, backend=backend, **kwargs)
    envs = SyncVectorEnv([lambda: GymCorridor(max_steps=12) for _ in range(N_ENVS)])
    by_arrays = NormVectorWrapper(envs, *setting_parts(), labeling=batch_label_arrays,
                                  backend=backend, **kwargs)
    by_atoms.reset(seed=3)
    by_arrays.reset(seed=3)
    rng = np.random.default_rng(3)
    seen = set()
    for _ in range(40):
        actions = rng.integers(4, size=N_ENVS)
        a, b = by_atoms.step(actions), by_arrays.step(actions)
        np.testing.assert_array_equal(a[4]["ns"], b[4]["ns"])
        np.testing.assert_array_equal(a[1], b[1])
        seen |= set(a[4]["ns"].ravel().tolist())
    assert seen == {0, 1, 2}
    bad = NormVectorWrapper(SyncVectorEnv([GymCorridor] * 2), *setting_parts(), reward="none",
                            labeling=lambda o, a, i, e: {"active": np.zeros((2, 4), bool)})
    bad.reset(seed=0)
    with pytest.raises(LabelingError, match=r"a batch of 2 frames of 'active' is \(2, 1, 4\)"):
        bad.step(np.zeros(2, int))
