"""normrl's PPO with --shield and --cost-limit on a wrapped functional environment: the
shielded run commits no violation in training where the same run unshielded does, and the
Lagrange multiplier rises while the episodes' cost is above the limit."""

from __future__ import annotations

import dataclasses

import jax
import numpy as np
import pytest

import normrl
from normrl.errors import NormrlError
from normrl.functional import ShieldError
from normrl.train.config import TrainConfig
from normrl.train.ppo import PPO, init_vmapped, train_chunk_vmapped
from tests.train.toy_env import Corridor as PlainCorridor
from tests.corridor import DOMAIN, GROUNDING, INSTITUTION, Corridor, labels

CONFIG = TrainConfig(preset="none", num_envs=16, num_steps=32, minibatch_size=256, epochs=2,
                     hidden=(32,), lr=3e-3, entropy=0.01, precision="float32",
                     total_steps=16 * 32 * 6)


def train(**changes):
    env = normrl.wrap(Corridor(), INSTITUTION, DOMAIN, GROUNDING, labeling=labels)
    trainer = PPO(dataclasses.replace(CONFIG, **changes).validate(), env, env.make_params())
    runners = init_vmapped(trainer, jax.random.split(jax.random.key(0), 1))
    _, metrics = train_chunk_vmapped(trainer, runners, trainer.config.num_updates)
    return jax.tree.map(lambda x: np.asarray(x)[0], metrics)  # one trial


def test_the_shielded_run_commits_no_violation_and_the_unshielded_one_does():
    plain = train(cost_limit=(0.0,))
    shielded = train(shield=True, cost_limit=(0.0,))
    assert plain["training_violations"].sum() > 0  # the same run without the shield violates
    assert shielded["training_violations"].sum() == 0 and shielded["shield_fallbacks"].sum() == 0
    assert shielded["episodes"].sum() > 0 and np.isfinite(shielded["policy_loss"]).all()
    # PPO-Lagrangian: the cost above the limit drives the multiplier up; at zero it stays put
    assert plain["episode_cost"].max() > 0 and plain["lagrange_multiplier"][-1, 0] > 0
    np.testing.assert_array_equal(shielded["lagrange_multiplier"], 0.0)
    assert np.isfinite(plain["cost_value_loss"]).all()


def test_shield_on_an_environment_without_norm_states_is_one_error():
    env = PlainCorridor()
    with pytest.raises(ShieldError, match="cannot shield Corridor.*needs a state that keeps "
                                          "each norm's state"):
        PPO(dataclasses.replace(CONFIG, shield=True), env, env.default_params())


def test_per_norm_limits_must_match_the_institution():
    env = normrl.wrap(Corridor(), INSTITUTION, DOMAIN, GROUNDING, labeling=labels)
    with pytest.raises(NormrlError, match="gives 2 numbers and the institution has 3 norms"):
        PPO(dataclasses.replace(CONFIG, cost_limit=(1.0, 1.0)), env, env.make_params())
