"""Independent PPO through the one-step shield over joint actions: the joint action drawn agent
by agent is always one the shield allows, shielded training commits no violation where the
same policy unshielded does, an all-masked step falls back to every action with finite
losses, and the trained policies are evaluated with the shield and without it."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from normrl.functional.shield import ShieldError, allow_all_if_empty
from normrl.train.config import TrainConfig
from normrl.train.ippo import IPPO, init_vmapped, train_chunk_vmapped
from normrl.train.ippo_evaluate import evaluate_agents
from normrl.train.joint_shield import MAX_JOINT_ACTIONS, choose_joint, joint_shield
from tests.wrap.shield_worlds import two_walkers

ENVS, STEPS, UPDATES = 16, 16, 2


def config(**kw) -> TrainConfig:
    base = TrainConfig(num_envs=ENVS, num_steps=STEPS, minibatch_size=128, epochs=1,
                       hidden=(16,), total_steps=ENVS * STEPS * UPDATES)
    return dataclasses.replace(base, **kw).validate()


@pytest.mark.parametrize("greedy", [False, True])
def test_the_joint_action_drawn_agent_by_agent_is_always_allowed(greedy):
    envs, actions = 256, 4
    key_logits, key_mask, key_cell, key_draw = jax.random.split(jax.random.key(0), 4)
    logits = jax.random.normal(key_logits, (2, envs, actions))
    allowed = jax.random.uniform(key_mask, (envs, actions, actions)) < 0.1
    # one allowed joint action at least in every environment (most have 0-3)
    cell = jax.random.randint(key_cell, (envs, 2), 0, actions)
    allowed = allowed.at[jnp.arange(envs), cell[:, 0], cell[:, 1]].set(True)
    action, masks = jax.jit(choose_joint, static_argnums=3)(logits, allowed, key_draw, greedy)
    rows = np.arange(envs)
    allowed, action, masks = np.asarray(allowed), np.asarray(action), np.asarray(masks)
    assert allowed[rows, action[0], action[1]].all()
    # agent 0 sees the actions some partner action completes, agent 1 those left by agent 0's
    np.testing.assert_array_equal(masks[0], allowed.any(axis=2))
    np.testing.assert_array_equal(masks[1], allowed[rows, action[0]])
    assert masks[0, rows, action[0]].all() and masks[1, rows, action[1]].all()


def test_a_joint_norm_is_kept_where_masks_against_the_others_actions_are_not():
    # equals(Pay, ReceivePayment): both act (1, 1) or neither does (0, 0)
    allowed = jnp.broadcast_to(jnp.eye(2, dtype=bool), (512, 2, 2))
    logits = jnp.zeros((2, 512, 2))
    action, _ = choose_joint(logits, allowed, jax.random.key(1))
    assert bool(jnp.all(action[0] == action[1]))
    # each agent masked against the other's current (unshielded) draw, then redrawn: they part
    current = jax.random.bernoulli(jax.random.key(2), 0.5, (2, 512)).astype(jnp.int32)
    against = jnp.stack([allowed[jnp.arange(512), :, current[1]],
                         allowed[jnp.arange(512), current[0], :]])
    redrawn = jax.random.categorical(jax.random.key(3), jnp.where(against, 0.0, -jnp.inf))
    assert bool(jnp.any(redrawn[0] != redrawn[1]))


@pytest.fixture(scope="module")
def walkers():
    env = two_walkers()
    return env, env.make_params()


def _train(env, params, **flags):
    trainer = IPPO(config(**flags), env, params)
    runners = init_vmapped(trainer, jax.random.split(jax.random.key(0), 1))
    runners, metrics = train_chunk_vmapped(trainer, runners, UPDATES)
    return trainer, runners, jax.device_get(metrics)


def test_shielded_ippo_commits_no_violation_and_its_policy_alone_does(walkers):
    env, params = walkers
    trainer, runners, metrics = _train(env, params, shield=True)
    assert metrics["training_violations"].shape == (1, UPDATES, env.monitor.num_norms)
    assert metrics["training_violations"].sum() == 0 and metrics["shield_fallbacks"].sum() == 0
    assert all(np.isfinite(metrics[k]).all() for k in ("policy_loss", "entropy", "value_loss"))

    one = jax.tree.map(lambda x: x[0], runners.params)
    through = evaluate_agents(trainer, one, episodes=32, shield=True, max_steps=30)
    alone = evaluate_agents(trainer, one, episodes=32, shield=False, max_steps=30)
    assert through["shield"] and not alone["shield"]
    assert max(through["norm_violation_rate"]) == 0.0 and through["shield_fallbacks"] == 0
    # the shield does not cheat: alone, the same (nearly uniform) walkers pay away from the till
    assert max(alone["norm_violation_rate"]) > 0.0


def test_a_step_where_every_joint_action_violates_allows_all_and_is_counted(walkers):
    env, params = walkers
    trainer = IPPO(config(shield=True), env, params)
    actions = trainer.shield.num_actions
    # every joint action would violate: the shield's own fallback allows them all
    def nothing_allowed(key, state, p):
        allowed, fallback = allow_all_if_empty(jnp.zeros(actions * actions, bool))
        return allowed.reshape(actions, actions), fallback

    trainer.shield.joint_mask = nothing_allowed
    runners = init_vmapped(trainer, jax.random.split(jax.random.key(0), 1))
    _, metrics = train_chunk_vmapped(trainer, runners, UPDATES)
    metrics = jax.device_get(metrics)
    assert (metrics["shield_fallbacks"] == ENVS * STEPS).all()
    for name in ("policy_loss", "value_loss", "entropy", "approx_kl"):
        assert np.isfinite(metrics[name]).all(), name
    # allowed all, the walkers act freely again and violate
    assert metrics["training_violations"].sum() > 0


def test_too_many_joint_actions_are_refused_in_one_line(walkers, monkeypatch):
    env, params = walkers
    monkeypatch.setattr("normrl.train.joint_shield.MAX_JOINT_ACTIONS", 15)
    with pytest.raises(ShieldError, match="2 agents have 4 actions each, 16 joint actions"):
        joint_shield(env, params, "TwoWalkers")
    assert MAX_JOINT_ACTIONS >= 8 ** 2  # the market's robots



def test_normrl_train_points_a_multi_agent_environment_to_independent_ppo(capsys, tmp_path):
    from normrl.cli import main

    out = tmp_path / "run"
    assert main(["train", "--env", "Market-v0", "--institution", "market", "--shield",
                 "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Market-v0 has 2 agents" in err[0] and "reproduce exp5" in err[0]
    assert not (out / "config.json").exists()
