"""The Taxi example (examples/taxi): its grounding and labeling on Gymnasium's Taxi."""

from __future__ import annotations

import importlib.util
import json
import sys
from collections import deque

import pytest

gymnasium = pytest.importorskip("gymnasium")

from normrl.cli import main


@pytest.fixture(scope="module")
def taxi(root):
    spec = importlib.util.spec_from_file_location("examples_taxi", root / "examples/taxi/taxi.py")
    module = importlib.util.module_from_spec(spec)
    # check_env recreates the env from env.spec, which imports the wrappers' modules by name
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    yield module
    del sys.modules[spec.name]


def route(env, cell) -> list[int]:
    """Shortest moves from the taxi's cell to ``cell`` (breadth-first on Taxi's model)."""
    taxi = env.unwrapped
    start = int(taxi.s)
    came = {start: None}
    queue, state = deque([start]), start
    while queue:
        state = queue.popleft()
        if tuple(taxi.decode(state))[:2] == tuple(cell):
            break
        for action in range(4):
            nxt = taxi.P[state][action][0][1]
            if nxt not in came:
                came[nxt] = (state, action)
                queue.append(nxt)
    moves = []
    while came[state] is not None:
        state, action = came[state]
        moves.append(action)
    return moves[::-1]


def drive(env, actions):
    for action in actions:
        out = env.step(action)
    return out


@pytest.mark.parametrize("institution", ["ride", "store"])
def test_a_direct_ride_adheres_and_verify_agrees(taxi, institution, tmp_path, capsys):
    env = taxi.make_env(institution, record=str(tmp_path / "ride.jsonl"))
    env.reset(seed=7)
    t = env.unwrapped
    passenger, destination = list(t.decode(t.s))[2:]
    shortest = taxi.shortest_ride(env)
    first = route(env, t.locs[passenger]) + [4]
    drive(env, first)
    second = route(env, t.locs[destination]) + [5]
    _, reward, terminated, _, info = drive(env, second)
    assert info["adheres"] and terminated and reward > 1.0
    assert len(first) + len(second) == shortest
    capsys.readouterr()
    files = [str(p) for p in taxi.INSTITUTIONS[institution]]
    assert main(["verify", *files, str(tmp_path / "ride.jsonl"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["adheres"]


def test_wrong_pickups_and_dropoffs_are_violations(taxi):
    env = taxi.make_env("ride", reward="none")
    env.reset(seed=3)
    t = env.unwrapped
    passenger = list(t.decode(t.s))[2]
    moves = route(env, t.locs[passenger])
    assert moves, "seed 3 must not start on the passenger"
    _, _, _, _, info = env.step(4)  # a pickup away from the passenger
    assert info["ns_letters"][0] == "v"
    env.reset(seed=3)
    drive(env, moves + [4])
    _, _, _, _, info = env.step(5)  # dropping the passenger at their own stand
    assert info["ns_letters"][1] == "v" and not info["adheres"]


@pytest.mark.filterwarnings("ignore:.*different from the unwrapped version")
def test_check_env_on_the_wrapped_taxi(taxi):
    from gymnasium.utils.env_checker import check_env

    assert taxi.make_env(features="factored").observation_space.shape == (19 + 3 * 4,)
    env = taxi.make_env()
    assert env.observation_space.shape == (500 + 3 * 4,)
    check_env(env, skip_render_check=True)


def test_batch_labeler_equals_the_per_env_labeler(taxi):
    """BatchTaxiLabeler (bool arrays for a batch) gives each Taxi the atoms TaxiLabeler does."""
    import numpy as np
    from gymnasium.vector import AutoresetMode, SyncVectorEnv

    envs = SyncVectorEnv([lambda: gymnasium.make(taxi.taxi_id()) for _ in range(6)],
                         autoreset_mode=AutoresetMode.DISABLED)
    batch, singles = taxi.BatchTaxiLabeler(6), [taxi.TaxiLabeler() for _ in range(6)]
    obs, infos = envs.reset(seed=0)
    everything = np.ones(6, bool)
    batch.reset(obs, infos, envs, everything)
    for i, e in enumerate(envs.envs):
        singles[i].reset(obs[i], {}, e)
    from normrl.adapters.norm_core import AtomIndex
    from normrl.domain import load_domain

    index = AtomIndex(load_domain(taxi.HERE / "taxi.domain.yaml"))
    rng = np.random.default_rng(0)
    used = 0
    for _ in range(300):
        actions = rng.integers(6, size=6)
        obs, _, terminated, truncated, infos = envs.step(actions)
        arrays = batch(obs, actions, infos, envs)
        for i, e in enumerate(envs.envs):
            expected = index.frame(index.key(singles[i](obs[i], actions[i], {}, e)))
            got = index.frame(index.key({c: v[i] for c, v in arrays.items()}))
            for cls in expected:
                np.testing.assert_array_equal(got[cls], expected[cls], err_msg=cls)
            used += int(expected["used"].any())
        done = terminated | truncated
        if done.any():
            obs, infos = envs.reset(options={"reset_mask": done})
            batch.reset(obs, infos, envs, done)
            for i in np.flatnonzero(done):
                singles[i].reset(obs[i], {}, envs.envs[i])
    assert used > 0
