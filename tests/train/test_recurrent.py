"""The recurrent (GRU) policy: it remembers, its update replays its rollout exactly, and
every tool that plays a checkpoint (evaluate, the trials' evaluation, render) carries its
memory."""

from __future__ import annotations

import dataclasses
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from toy_env import RECALL_DELAY, Recall

from normrl.errors import NormrlError
from normrl.train import ppo
from normrl.train.config import TrainConfig, with_preset
from normrl.train.evaluate import evaluate, load_policy, network_policy
from normrl.train.metrics import read_metrics
from normrl.train.networks import (
    actor_critic,
    init_actor_critic,
    init_recurrent_actor_critic,
    initial_memory,
    memory_size,
    policy_step,
    recurrent_sequence,
)
from normrl.train.ppo import PPO, init_vmapped, train_chunk_vmapped
from normrl.train.ppo_recurrent import RecurrentPPO
from normrl.train.run import run_training

RECALL = TrainConfig(preset="none", num_envs=16, num_steps=32, minibatch_size=128, epochs=4,
                     lr=3e-3, hidden=(32,), total_steps=16 * 32 * 40, entropy=1e-2)


def _train_recall(config: TrainConfig, trainer_class):
    env = Recall()
    trainer = trainer_class(config.validate(), env, env.default_params())
    runners = init_vmapped(trainer, jax.random.split(jax.random.key(0), 1))
    runners, metrics = train_chunk_vmapped(trainer, runners, config.num_updates)
    return env, jax.tree.map(lambda x: x[0], runners.params), np.asarray(
        metrics["adherence_rate"])[0]


@pytest.fixture(scope="module")
def recall_policy():
    return _train_recall(dataclasses.replace(RECALL, recurrent=16), RecurrentPPO)


def test_a_recurrent_policy_learns_to_recall_where_a_feed_forward_one_cannot(recall_policy):
    _, _, remembered = recall_policy
    _, _, memoryless = _train_recall(RECALL, PPO)
    assert remembered[:3].mean() < 0.65 and memoryless[:3].mean() < 0.65  # chance: 0.5
    assert remembered[-5:].mean() > 0.95
    assert memoryless[-5:].mean() < 0.7  # the cue is gone when the answer is due


def test_evaluation_and_the_gif_policy_carry_the_memory(recall_policy):
    from normrl.train.render import greedy_policy

    env, params, _ = recall_policy
    result = evaluate(env, env.default_params(), params, episodes=64, max_steps=RECALL_DELAY + 1)
    assert result.adherence_rate > 0.95
    for cue in (0, 1):  # one episode at a time, as the GIF recorder plays it
        act = greedy_policy(params)
        obs, state = env.reset(jax.random.key(0), env.default_params())
        state = state._replace(cue=jnp.int32(cue))
        obs = env.observe(state)
        for _ in range(RECALL_DELAY + 1):
            action = act(obs)
            obs, state, *_ = env.step(None, state, action, env.default_params())
        assert action == cue


def test_the_update_replays_exactly_what_the_rollout_computed():
    params = init_recurrent_actor_critic(jax.random.key(0), 5, 3, (16,), 8)
    steps, batch = 7, 4
    obs = jax.random.normal(jax.random.key(1), (steps, batch, 5))
    first = jax.random.bernoulli(jax.random.key(2), 0.3, (steps, batch))
    start = jax.random.normal(jax.random.key(3), (batch, 8))
    memory, logits, values = start, [], []
    for t in range(steps):  # the rollout: one step at a time, memory zeroed at an episode start
        memory = jnp.where(first[t][:, None], 0.0, memory)
        step_logits, value, memory = policy_step(params, obs[t], memory)
        logits.append(step_logits)
        values.append(value)
    replay_logits, replay_values = recurrent_sequence(params, obs, first, start)
    np.testing.assert_allclose(np.stack(logits), replay_logits, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(np.stack(values), replay_values, rtol=1e-5, atol=1e-6)


def test_the_memory_is_what_the_outputs_depend_on():
    params = init_recurrent_actor_critic(jax.random.key(0), 5, 3, (16,), 8)
    obs = jax.random.normal(jax.random.key(1), (6, 2, 5))
    first = jnp.zeros((6, 2), bool).at[3].set(True)
    a, _ = recurrent_sequence(params, obs, first, jnp.zeros((2, 8)))
    b, _ = recurrent_sequence(params, obs, first, jnp.ones((2, 8)))
    assert not np.allclose(a[:3], b[:3])  # before the episode start: the old memory matters
    np.testing.assert_allclose(a[3:], b[3:], rtol=1e-6)  # after it, it is forgotten


def test_a_feed_forward_network_has_an_empty_memory():
    params = init_actor_critic(jax.random.key(0), 5, 3, (16,))
    obs = jax.random.normal(jax.random.key(1), (4, 5))
    memory = initial_memory(params, 4)
    logits, value, after = policy_step(params, obs, memory)
    expected_logits, expected_value = actor_critic(params, obs)
    assert memory_size(params) == 0 and after.shape == (4, 0)
    np.testing.assert_array_equal(logits, expected_logits)
    np.testing.assert_array_equal(value, expected_value)


STORE_EXPLICIT = {"env", "view", "reward", "total_steps", "seeds", "out", "log_every",
                  "checkpoint_every", "recurrent", "num_envs", "num_steps", "minibatch_size",
                  "hidden"}


def _store_config(tmp_path, name, **changes) -> TrainConfig:
    base = TrainConfig(env="Store3-v0", view="abstract", reward="restart_after_violation",
                       recurrent=16, num_envs=16, num_steps=16, minibatch_size=64,
                       hidden=(32,), total_steps=6 * 16 * 16, seeds=2, log_every=1,
                       checkpoint_every=2, out=str(tmp_path / name))
    return with_preset(base, STORE_EXPLICIT | set(changes)).validate()


def test_a_recurrent_run_resumes_to_the_same_metrics(tmp_path, monkeypatch):
    run_training(_store_config(tmp_path, "whole"), progress=False)
    calls, real_chunk = {"n": 0}, ppo.train_chunk_vmapped

    def dying_chunk(*args):
        calls["n"] += 1
        if calls["n"] == 4:
            raise KeyboardInterrupt
        return real_chunk(*args)

    monkeypatch.setattr(ppo, "train_chunk_vmapped", dying_chunk)
    with pytest.raises(KeyboardInterrupt):
        run_training(_store_config(tmp_path, "resumed"), progress=False)
    monkeypatch.undo()
    run_training(_store_config(tmp_path, "resumed"), resume=True, progress=False)
    skip = {"steps_per_second"}
    a = read_metrics(tmp_path / "whole" / "metrics.csv")
    b = read_metrics(tmp_path / "resumed" / "metrics.csv")
    assert len(a) == len(b) == 12
    for x, y in zip(a, b):
        assert {k: v for k, v in x.items() if k not in skip} == \
               {k: v for k, v in y.items() if k not in skip}


def test_a_recurrent_checkpoint_evaluates_renders_and_refuses_a_feed_forward_fine_tune(
        tmp_path, capfd):
    from normrl.cli import main
    from normrl.experiments.evaluation import evaluate_trials

    config = _store_config(tmp_path, "run", total_steps=2 * 16 * 16)
    run_training(config, progress=False)
    checkpoint = tmp_path / "run" / "checkpoint.npz"
    params, loaded, _ = load_policy(checkpoint, 1)
    assert loaded.recurrent == 16 and memory_size(params) == 16
    assert network_policy(params).initial(3).shape == (3, 16)

    assert main(["evaluate", str(checkpoint), "--episodes", "4", "--plan", "0", "--json"]) == 0
    assert json.loads(capfd.readouterr().out)["episodes"] == 4
    trials = evaluate_trials(checkpoint, episodes=3, plan=0)
    assert len(trials.trials) == 2
    gif = tmp_path / "a.gif"
    assert main(["render", "Store3-v0", "--checkpoint", str(checkpoint), "-o", str(gif),
                 "--steps", "5"]) == 0
    assert json.loads(capfd.readouterr().out)["frames"] == 6

    feed_forward = dataclasses.replace(config, recurrent=0, init_from=str(checkpoint),
                                       out=str(tmp_path / "fine"))
    with pytest.raises(NormrlError, match="--recurrent 16"):
        run_training(feed_forward, progress=False)


def test_recurrent_minibatches_must_be_whole_rollouts():
    with pytest.raises(NormrlError, match="multiple of the time horizon"):
        TrainConfig(preset="none", recurrent=8, num_envs=16, num_steps=32,
                    minibatch_size=16).validate()
    with pytest.raises(NormrlError, match="--recurrent must be 0"):
        TrainConfig(recurrent=-1).validate()
    TrainConfig(preset="none", recurrent=8, num_envs=16, num_steps=32,
                minibatch_size=128).validate()


def test_the_multi_agent_trainer_refuses_a_recurrent_config():
    from normrl.train.ippo import IPPO

    with pytest.raises(NormrlError, match="single-agent"):
        IPPO(TrainConfig(recurrent=8), None, None)
