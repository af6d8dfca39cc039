"""NormWrapper on a toy environment with known labels (gymnasium only, no SB3)."""

from __future__ import annotations

import json

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

from normrl.adapters.norm_wrapper import LabelingError, NormWrapper
from normrl.semantics.timeline import read_trajectory

from gymnasium import spaces

from tests.corridor import (ACTIONS, DOMAIN_TEXT, GROUNDING_TEXT, INSTITUTION_TEXT, PAY, RIGHT,
                            SHELF, TAKE, TILL, GymCorridor, label, setting_parts)


def wrapped(**kwargs) -> NormWrapper:
    return NormWrapper(GymCorridor(), *setting_parts(), labeling=label, **kwargs)


def setting_files(tmp_path) -> list[str]:
    (tmp_path / "i.yaml").write_text(INSTITUTION_TEXT)
    (tmp_path / "d.yaml").write_text(DOMAIN_TEXT)
    (tmp_path / "g.yaml").write_text(GROUNDING_TEXT)
    return [str(tmp_path / n) for n in ("i.yaml", "d.yaml", "g.yaml")]


def test_norm_states_equal_normrl_verify_on_the_recorded_trajectory(tmp_path, capsys):
    from normrl.cli import main

    files = setting_files(tmp_path)
    env = NormWrapper(GymCorridor(), *files, labeling=label, reward="none",
                      record=tmp_path / "ep{episode}.jsonl")
    rng = np.random.default_rng(0)
    seen: dict[int, list[list[int]]] = {}
    for episode in range(4):
        env.reset(seed=episode)
        states, done = [], False
        while not done:
            _, _, terminated, truncated, info = env.step(int(rng.integers(len(ACTIONS))))
            states.append(info["ns"].tolist())
            done = terminated or truncated
        seen[episode] = states
    env.close()
    verdicts = set()
    for episode, states in seen.items():
        path = tmp_path / f"ep{episode}.jsonl"
        assert read_trajectory(path, env.setting.domain).steps == len(states)
        capsys.readouterr()
        status = main(["verify", *files, str(path), "--json"])
        report = json.loads(capsys.readouterr().out)
        assert status == (0 if report["adheres"] else 1)
        for n, norm in enumerate(report["norms"]):
            column = [s[n] for s in states]
            expected = [[t, "nfv"[column[t]]] for t in range(len(column))
                        if t == 0 or column[t] != column[t - 1]]
            assert norm["changes"] == expected
            verdicts.add(norm["state"])
    assert verdicts >= {"v", "f"}  # random play reaches both verdicts, so the check has teeth


def test_info_reward_and_termination():
    env = wrapped(reward="stop_after_violation")
    _, info = env.reset(seed=0)
    assert info["ns_letters"] == "nnn" and info["cost"] == 0
    env.unwrapped.pos = SHELF  # take, walk to the till, pay
    _, reward, terminated, _, info = env.step(TAKE)
    assert info["ns_letters"][0] == "f" and not terminated
    assert reward == pytest.approx(1 / 3 - 1e-4)
    for _ in range(SHELF, TILL):
        _, _, _, _, info = env.step(RIGHT)
    _, reward, terminated, _, info = env.step(PAY)
    assert info["adheres"] and terminated and info["cost"] == 0
    assert reward == pytest.approx(2 / 3 + 1.0 - 1e-4)


def test_restart_after_violation_ends_at_the_violation():
    env = wrapped(reward="restart_after_violation")
    env.reset(seed=0)
    env.unwrapped.pos = 0
    _, _, terminated, _, info = env.step(PAY)  # pay with nothing taken: before is violated
    assert terminated and info["cost"] >= 1 and "v" in info["ns_letters"]
    env = wrapped(reward="restart_after_violation", terminate_on_violation=False)
    env.reset(seed=0)
    env.unwrapped.pos = 0
    assert not env.step(PAY)[2]


@pytest.mark.filterwarnings("ignore:.*different from the unwrapped version")
def test_check_env_passes():
    from gymnasium.utils.env_checker import check_env

    check_env(wrapped(reward="adherence", observe_norms=True), skip_render_check=True)
    check_env(wrapped(reward="none"), skip_render_check=True)


def test_observe_norms_appends_one_hot_states():
    env = wrapped(observe_norms=True)
    assert env.observation_space.shape == (5 + 3 * 3,)
    assert env.observation_space.dtype == np.float32
    obs, info = env.reset(seed=1)
    assert env.observation_space.contains(obs)
    np.testing.assert_array_equal(obs[5:].reshape(3, 3), np.eye(3)[info["ns"]])
    with pytest.raises(ValueError, match="1-D Box or a Dict"):
        NormWrapper(gymnasium.make("FrozenLake-v1"), *setting_parts(), labeling=label,
                    observe_norms=True)


def test_observe_norms_adds_a_norms_key_to_a_dict_observation():
    class DictCorridor(gymnasium.ObservationWrapper):
        def __init__(self, env):
            super().__init__(env)
            self.observation_space = spaces.Dict({"cell": env.observation_space,
                                                  "t": spaces.Discrete(100)})

        def observation(self, obs):
            return {"cell": obs, "t": 0}

    env = NormWrapper(DictCorridor(GymCorridor()), *setting_parts(), labeling=label,
                      observe_norms=True)
    assert set(env.observation_space.spaces) == {"cell", "t", "norms"}
    obs, info = env.reset(seed=1)
    assert env.observation_space.contains(obs)
    np.testing.assert_array_equal(obs["norms"].reshape(3, 3), np.eye(3)[info["ns"]])
    obs, *_ = env.step(2)
    assert env.observation_space.contains(obs)


ACTIVE_EXAMPLE, AT_EXAMPLE = '{"active": [["walker", "left"]]}', '{"at": [["walker", "shelf"]]}'


@pytest.mark.parametrize("output, message, example", [
    ({"active": [["walker", "tak"]]}, "unknown behavior \"tak\" in 'active' (did you mean 'take'?)",
     ACTIVE_EXAMPLE),
    ({"activ": [["walker", "take"]]}, "unknown class 'activ'", ACTIVE_EXAMPLE),
    ({"active": [["walker"]]}, "an atom of 'active' is [agent, behavior]", ACTIVE_EXAMPLE),
    ([["walker", "take"]], "expected a dict mapping classes to atoms, got list", ACTIVE_EXAMPLE),
    ({"at": np.zeros((2, 2), bool)}, "class 'at' given as an array of shape (2, 2)", AT_EXAMPLE),
    ({"active": [["walker", "take"]], "at": [["walker"]]}, "an atom of 'at' is [agent, object]",
     AT_EXAMPLE),
])
@pytest.mark.parametrize("backend", ["numpy", "jax"])
def test_bad_labels_get_one_clear_error(output, message, example, backend):
    def bad_label(obs, action, info, env):
        return output

    env = NormWrapper(GymCorridor(), *setting_parts(), labeling=bad_label, backend=backend)
    env.reset(seed=0)
    with pytest.raises(LabelingError) as caught:
        env.step(0)
    text = str(caught.value)
    assert message in text
    assert "labeling function" in text and "bad_label" in text and "step 0 of episode 0" in text
    assert "normrl verify" in text and "active, used, at, has" in text
    assert text.endswith(f"e.g. {example}")  # an example of the class that failed


def test_one_labeling_error_for_every_wrapper():
    import normrl.errors
    import normrl.functional

    # ``except LabelingError`` catches the Gymnasium wrappers' and the functional wrapper's
    assert LabelingError is normrl.functional.LabelingError is normrl.errors.LabelingError


def test_an_atom_of_one_name_says_name():
    from normrl.domain import parse_domain

    inst, _, grounding = setting_parts()
    domain = parse_domain(DOMAIN_WITH_A_ONE_NAME_CLASS)
    env = NormWrapper(GymCorridor(), inst, domain, grounding,
                      labeling=lambda o, a, i, e: {"alone": [["walker", "shelf"]]})
    env.reset(seed=0)
    with pytest.raises(LabelingError) as caught:
        env.step(0)
    text = str(caught.value)
    assert "an atom of 'alone' is [agent] (1 name), got" in text
    assert 'e.g. {"alone": [["walker"]]}' in text


DOMAIN_WITH_A_ONE_NAME_CLASS = DOMAIN_TEXT.replace("classes: {has: [agent, object]}",
                                                  "classes: {alone: [agent]}")


def test_setting_from_files_and_arrays(tmp_path):
    paths = setting_files(tmp_path)

    def array_label(obs, action, info, env):
        active = np.zeros((1, 4), bool)
        active[0, int(action)] = True
        return {"active": active}

    env = NormWrapper(GymCorridor(), *map(str, paths), labeling=array_label, reward="none")
    env.reset(seed=0)
    assert env.step(PAY)[4]["ns_letters"][2] == "v"  # pay with no take: before violated
    with pytest.raises(ValueError, match="unknown reward family 'adherance'"):
        NormWrapper(GymCorridor(), *paths, labeling=label, reward="adherance")
    with pytest.raises(ValueError, match="unknown agent 'bobby'"):
        NormWrapper(GymCorridor(), *paths, labeling=label, agent="bobby")


def test_jax_wrappers_of_one_setting_share_one_compilation():
    envs = [wrapped(reward="transitions", backend="jax") for _ in range(3)]
    advance = envs[0]._advance_jax
    assert all(env._advance_jax is advance for env in envs)
    for env in envs:
        env.reset(seed=0)
        for t in range(10):
            env.step(t % len(ACTIONS))
    assert advance._cache_size() == 1  # no step recompiled


def test_a_deep_copy_of_info_copies_the_inner_entries_and_shares_the_frozen_ones():
    """SB3's DummyVecEnv deep-copies every step's infos: the norm entries are immutable, so
    the copy shares them, and copies the rest as ``copy.deepcopy`` does."""
    import copy

    from normrl.adapters.norm_core import StepInfo, frozen

    info = StepInfo({"mask": np.ones(3), "seen": [1]}, ns=frozen([0, 2], np.int8), cost=1,
                    ns_letters="nv")
    copied = copy.deepcopy([info])[0]
    assert type(copied) is StepInfo and copied.keys() == info.keys()
    assert copied["mask"] is not info["mask"] and copied["seen"] is not info["seen"]
    np.testing.assert_array_equal(copied["mask"], info["mask"])
    assert copied["ns"] is info["ns"] and not copied["ns"].flags.writeable
    assert type(info["ns"] == 2) is np.ndarray  # what NumPy computes from it is plain
    thawed = info["ns"].copy()
    thawed[0] = 1  # a writable copy is an array like any other, and copies as one
    assert copy.deepcopy(thawed) is not thawed


def test_wrappers_of_one_setting_share_the_numpy_memo():
    """Copies of an env in a vector env compute each transition once between them."""
    first, second = (NormWrapper(GymCorridor(), *setting_parts(), labeling=label) for _ in range(2))
    other = NormWrapper(GymCorridor(), *setting_parts(), labeling=label, reward="none")
    assert first._automaton is second._automaton
    assert other._automaton is not first._automaton
    first.reset(seed=0)
    first.step(0)
    second.reset(seed=0)
    _, _, _, _, info = second.step(0)  # the transition first computed, looked up
    assert info["ns"].tolist() == first._ns.tolist()
