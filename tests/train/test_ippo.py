"""Independent PPO: two agents that must act together learn to, each from its own reward;
and the market trains end to end with metrics per agent."""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from normrl.functional.base import Environment, norm_info
from normrl.train.config import TrainConfig
from normrl.experiments.exp5 import run_exp5
from normrl.train.ippo import IPPO, init_vmapped, train_chunk_vmapped

LENGTH = 5


class State(NamedTuple):
    position: jax.Array  # int32[2]
    reached: jax.Array  # bool[2]
    time: jax.Array


class Meeting(Environment):
    """Two walkers in a corridor: each is rewarded for reaching the end (its own norm) and
    both when they 'pay' there in the same step (the joint norm), which ends the episode."""

    name, num_agents, agents, num_norms = "Meeting", 2, ("a", "b"), 1

    def default_params(self):
        return jnp.int32(30)

    @property
    def observation_size(self) -> int:
        return 2 * LENGTH + 1

    @property
    def num_actions(self) -> int:
        return 3  # left, right, pay

    def observe(self, state):
        own = jax.nn.one_hot(state.position, LENGTH)  # [2, L]
        time = jnp.broadcast_to(state.time / 30.0, (2, 1))
        return jnp.concatenate([own, own[::-1], time], axis=1)

    def reset(self, key, params):
        state = State(jnp.zeros(2, jnp.int32), jnp.zeros(2, bool), jnp.float32(0))
        return self.observe(state), state

    def step(self, key, state, action, params):
        move = jnp.where(action == 1, 1, 0) - jnp.where(action == 0, 1, 0)
        position = jnp.clip(state.position + move, 0, LENGTH - 1)
        at_end = position == LENGTH - 1
        joint = jnp.all((action == 2) & (state.position == LENGTH - 1))
        reward = 0.3 * (at_end & ~state.reached) + jnp.where(joint, 1.0, 0.0) - 1e-2
        state = State(position, state.reached | at_end, state.time + 1)
        ns = joint.astype(jnp.int8)[None]
        return (self.observe(state), state, reward.astype(jnp.float32), joint,
                state.time >= params, norm_info(ns, ns > 0))


def config(**kw) -> TrainConfig:
    base = TrainConfig(num_envs=16, num_steps=32, minibatch_size=256, epochs=4, lr=3e-3,
                       hidden=(32,), entropy=1e-2, total_steps=16 * 32 * 60, anneal_lr=False)
    return dataclasses.replace(base, **kw).validate()


# ~17 s alone on 2 cores (35 s when they are busy), most of it compiling
@pytest.mark.parametrize("shared", [False, True])
def test_two_agents_learn_to_meet(shared):
    env = Meeting()
    trainer = IPPO(config(), env, env.default_params(), shared=shared)
    runners = init_vmapped(trainer, jax.random.split(jax.random.key(0), 2))
    runners, metrics = train_chunk_vmapped(trainer, runners, 60)
    adherence = np.asarray(metrics["adherence_rate"])  # [seeds, updates]
    returns = np.asarray(metrics["episode_return"])  # [seeds, updates, agents]
    assert returns.shape == (2, 60, 2)
    assert (adherence[:, 0] < 0.2).all(), adherence[:, :5]  # random at first
    assert (adherence[:, -5:].mean(1) > 0.9).all(), adherence[:, -5:]
    assert (returns[:, -5:].mean(1) > returns[:, 0] + 0.5).all()
    actor = runners.params["actor"][0]["w"]
    if shared:  # one network, with the role one-hot as two extra inputs
        assert actor.shape == (2, env.observation_size + 2, 32)
    else:  # [seeds, agents, in, out]: separate weights
        assert not np.allclose(actor[:, 0], actor[:, 1])


@pytest.mark.slow  # compiling the market's training program takes ~60 s on 2 shared cores
def test_run_exp5_writes_per_agent_curves(tmp_path):
    # through the shield over joint actions: the market is the environment it is for
    c = config(num_envs=8, num_steps=8, minibatch_size=64, view="abstract",
               reward="transitions", institution="market", shield=True)
    summary = run_exp5(tmp_path, seeds=2, steps=8 * 8 * 10, items=3, max_steps=50, plan=1,
                       config=c, episodes=4)
    import json
    curves = json.loads((tmp_path / "curves.json").read_text())
    assert curves["agents"] == ["robby", "kobby"]
    assert np.asarray(curves["episode_return"]).shape[1:] == (2, 2)  # [chunks, seeds, agents]
    assert np.asarray(curves["adherence_rate"]).shape[1:] == (2,)
    assert all(np.isfinite(np.asarray(curves[k])).all()
               for k in ("episode_return", "adherence_rate", "episode_length"))
    assert set(summary["final_return"]) == {"robby", "kobby"}
    assert summary["buyer_alone_optimum"] >= 3  # pick, reach the register, pay
    norms = len(summary["norms"])
    assert np.asarray(summary["training_violations"]).shape == (2, norms)
    assert np.asarray(summary["shield_fallbacks"]).shape == (2,)
    shielded, alone = summary["evaluation"]["shielded"], summary["evaluation"]["unshielded"]
    assert len(shielded) == len(alone) == 2 and all(e["shield"] for e in shielded)
    assert all(len(e["norm_violation_rate"]) == norms and 0 <= e["adherence_rate"] <= 1
               for e in shielded + alone)
    assert (tmp_path / "exp5.png").exists()


def test_exp5_settings_keep_the_papers_beside_the_tuned_one():
    from normrl.experiments.exp5 import setting_config
    from normrl.train.config import with_preset

    paper, shared = setting_config("exp5", "fast")
    assert not shared and paper == with_preset(TrainConfig(
        env="Market-v0", institution="market", view="abstract",
        reward="restart_after_violation"))
    tuned, shared = setting_config("exp5-tuned", "fast")
    # one network for both robots; beside the paper's hyper-parameters, three fields differ
    assert shared and tuned == dataclasses.replace(paper, observe_at=True, anneal_entropy=True,
                                                   anneal_lr=False)
