"""Training on the real store: it resumes exactly, evaluation measures optimality, the
throughput leaves compilation out. (That it learns: the README's main job, tests/test_readme.py.)"""

from __future__ import annotations

import dataclasses
import importlib.util

import jax
import numpy as np
import pytest

from normrl.train import ppo
from normrl.train.config import TrainConfig, with_preset
from normrl.train.evaluate import evaluate, initial_states, plan_policy, planner_optimum
from normrl.train.metrics import read_metrics
from normrl.envs.store.planner import shortest_plan
from normrl.train.run import make_env, run_training

EXPLICIT = {"env", "view", "reward", "total_steps", "seeds", "out", "log_every",
            "checkpoint_every"}


def config(tmp_path, name, **changes) -> TrainConfig:
    base = TrainConfig(env="Store3-v0", view="abstract", reward="restart_after_violation",
                       out=str(tmp_path / name), **changes)
    return with_preset(base, EXPLICIT | set(changes)).validate()


def test_resume_ends_with_the_same_metrics(tmp_path, monkeypatch):
    small = dict(total_steps=6 * 128 * 64, seeds=2, log_every=1, checkpoint_every=2)
    whole = run_training(config(tmp_path, "whole", **small), progress=False)
    assert len(whole.summary["steps_to_99"]) == 2

    calls, real_chunk = {"n": 0}, ppo.train_chunk_vmapped

    def dying_chunk(*args):
        calls["n"] += 1
        if calls["n"] == 4:  # killed after the checkpoint at update 2, before update 4's
            raise KeyboardInterrupt
        return real_chunk(*args)

    monkeypatch.setattr(ppo, "train_chunk_vmapped", dying_chunk)
    interrupted = config(tmp_path, "resumed", **small)
    with pytest.raises(KeyboardInterrupt):
        run_training(interrupted, progress=False)
    monkeypatch.undo()
    run_training(dataclasses.replace(interrupted), resume=True, progress=False)

    skip = {"steps_per_second"}
    a = read_metrics(tmp_path / "whole" / "metrics.csv")
    b = read_metrics(tmp_path / "resumed" / "metrics.csv")
    assert [r["update"] for r in a] == [r["update"] for r in b]
    for x, y in zip(a, b):
        assert {k: v for k, v in x.items() if k not in skip} == \
               {k: v for k, v in y.items() if k not in skip}
    assert whole.summary["env_steps_per_seed"] == 6 * 128 * 64


def test_evaluating_the_planner_gives_optimality_one():
    cfg = TrainConfig(env="Store3-v0", view="abstract", institution="store-basic")
    env, env_params = make_env(cfg)
    episodes = 4
    states = initial_states(env, env_params, episodes, seed=3)
    optimum = planner_optimum(env, env_params)
    lengths = optimum(states).astype(int)
    plans = np.zeros((episodes, lengths.max()), dtype=np.int32)
    for i in range(episodes):
        actions = shortest_plan(env, env_params, jax.tree.map(lambda x: x[i], states)).actions
        plans[i, : len(actions)] = actions
    result = evaluate(env, env_params, plan_policy(plans), episodes, seed=3, optimum=optimum,
                      max_steps=int(lengths.max()) + 2)
    assert result.adherence_rate == 1.0
    assert result.length_ratio == pytest.approx(1.0)
    assert result.norm_violation_rate == [0.0] * len(result.norms)


def test_search_cost_splits_the_planners_episodes_at_first_sight(root):
    spec = importlib.util.spec_from_file_location("analysis_search_cost",
                                                  root / "scripts/analysis/search_cost.py")
    search_cost = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(search_cost)
    episodes, first_sight = 6, {}
    for frame_stack in (1, 3):  # the same episodes, the same first sight
        env, env_params = make_env(TrainConfig(env="Store3-v0", view="abstract",
                                               institution="store-basic",
                                               frame_stack=frame_stack))
        states = initial_states(env, env_params, episodes, seed=0)  # the script plays seed 0
        optimum = planner_optimum(env, env_params)
        plans = [env.plan(env_params, jax.tree.map(lambda x, i=i: x[i], states)).actions
                 for i in range(episodes)]
        table = np.zeros((episodes, max(map(len, plans))), dtype=np.int32)
        for i, actions in enumerate(plans):
            table[i, : len(actions)] = actions
        _, length, adheres, sight_t, sight_state = search_cost.first_sight_episodes(
            env, env_params, plan_policy(table), episodes, "Goods",
            max_steps=table.shape[1] + 2)
        sight_t, length = np.asarray(sight_t), np.asarray(length)
        assert np.asarray(adheres).all() and (sight_t >= 0).all()
        np.testing.assert_array_equal(length, [len(p) for p in plans])
        # the rest of a shortest episode is a shortest episode from where it stands
        np.testing.assert_array_equal(optimum(sight_state), length - sight_t)
        assert (sight_t < length).all() and (sight_t > 0).any()
        first_sight[frame_stack] = sight_t
    np.testing.assert_array_equal(first_sight[1], first_sight[3])


def test_the_step_penalty_reaches_the_reward_and_is_checked():
    from normrl.cli import build_parser
    from normrl.errors import NormrlError
    from normrl.train.config import config_from_args

    args = build_parser().parse_args(["train", "--env", "Store3-v0", "--step-penalty", "0.01"])
    cfg = config_from_args(args)
    assert cfg.step_penalty == 0.01
    env, params = make_env(cfg)
    _, state = env.reset(jax.random.PRNGKey(0), params)
    turn = 2  # a turn in place: possible anywhere, no norm moves
    reward = env.step(jax.random.PRNGKey(1), state, turn, params)[2]
    assert float(np.asarray(reward).ravel()[0]) == pytest.approx(-0.01)
    default_env, default_params = make_env(TrainConfig(env="Store3-v0"))
    reward = default_env.step(jax.random.PRNGKey(1), state, turn, default_params)[2]
    assert float(np.asarray(reward).ravel()[0]) == pytest.approx(-1e-4)
    with pytest.raises(NormrlError, match="--step-penalty"):
        TrainConfig(step_penalty=-1.0).validate()


def test_the_near_radius_reaches_the_observation():
    from normrl.envs.store.generator import FREE

    def near_pay_place(cfg, distance):
        env, params = make_env(cfg)
        _, state = env.reset(jax.random.PRNGKey(0), params)
        register = np.asarray(env._fixed_cells[0])
        base = np.asarray(env._base)
        cells = [c for c in np.argwhere(base == FREE)
                 if np.abs(c - register).max() == distance]
        state = state.replace(pos=jax.numpy.asarray(cells[0], dtype=state.pos.dtype))
        obs = np.asarray(env.observe(state, params))
        per_art = env.num_arts + 1  # near and has: each art, then "other item"
        near = obs[-2 * per_art:-per_art]
        return near[env.institution.arts.index("PayPlace")]

    base = TrainConfig(env="Store3-v0", view="abstract")
    assert near_pay_place(base, 2) == 1.0 and near_pay_place(base, 1) == 1.0
    tight = dataclasses.replace(base, near_radius=1)
    assert near_pay_place(tight, 2) == 0.0 and near_pay_place(tight, 1) == 1.0
    assert TrainConfig.from_json(tight.to_json()).near_radius == 1


def test_a_ragged_last_chunk_is_kept_out_of_the_throughput(tmp_path):
    """A last chunk shorter than --log-every is a new program, compiled when it first runs:
    the reported env steps/s after compilation must not count that compile. 25 updates in
    chunks of 8 run three chunks of 8 and one of 1; the first of each length compiles, so the
    figure counts the other two chunks' 16 updates, of every trial."""
    seeds, per_update = 2, 8 * 16
    summary = run_training(config(tmp_path, "ragged", total_steps=25 * per_update, num_envs=8,
                                  num_steps=16, minibatch_size=64, epochs=1, hidden=(16,),
                                  log_every=8, checkpoint_every=1000, seeds=seeds),
                           progress=False).summary
    assert summary["env_steps_per_seed"] == 25 * per_update
    assert summary["timed_env_steps"] == 16 * per_update * seeds
    assert summary["env_steps_per_second"] > 0 and summary["compile_seconds"] > 0
