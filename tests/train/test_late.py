"""The late part of training (--late-fraction): its discount and step penalty take over at
update ``late_start`` exactly, read from the runner's update counter (so chunks and resumes
agree), and a configuration that changes nothing or is out of range is refused."""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from toy_env import Corridor

from normrl.errors import NormrlError
from normrl.train import late as late_module
from normrl.train.checkpoint import config_from_json
from normrl.train.config import TrainConfig
from normrl.train.ippo import IPPO
from normrl.train.ppo import PPO, init_vmapped, train_chunk_vmapped

UPDATES = 4
CONFIG = TrainConfig(preset="none", num_envs=16, num_steps=32, minibatch_size=128, epochs=2,
                     lr=3e-3, hidden=(32,), total_steps=16 * 32 * UPDATES, entropy=1e-2)


class Penalty(NamedTuple):
    step_penalty: Any


@chex.dataclass(frozen=True)
class CorridorParams:
    time_limit: Any
    reward: Penalty


class PenalisedCorridor(Corridor):
    """The corridor with its step penalty in its parameters, as a normrl environment has it."""

    def default_params(self):
        return CorridorParams(time_limit=jnp.int32(30), reward=Penalty(jnp.float32(1e-2)))

    def step(self, key, state, action, params):
        obs, state, reward, terminated, truncated, info = super().step(
            key, state, action, params.time_limit)
        return obs, state, reward + 1e-2 - params.reward.step_penalty, terminated, truncated, info


def run(config: TrainConfig, chunks=(UPDATES,)):
    env = PenalisedCorridor()
    trainer = PPO(config, env, env.default_params())
    runners = init_vmapped(trainer, jax.random.split(jax.random.key(5), 1))
    parts = []
    for chunk in chunks:
        runners, metrics = train_chunk_vmapped(trainer, runners, chunk)
        parts.append(metrics)
    return {k: np.concatenate([np.asarray(m[k])[0] for m in parts]) for k in parts[0]}


def late(**changes) -> TrainConfig:
    return dataclasses.replace(CONFIG, late_fraction=0.5, **changes).validate()


def test_the_late_values_take_over_at_late_start_in_a_later_chunk():
    config = late(late_gamma=0.5, late_step_penalty=0.5)
    start = config.late_start
    assert start == UPDATES // 2
    np.testing.assert_array_equal(
        np.asarray(late_module.gamma_at(config, jnp.arange(UPDATES))),
        np.float32([0.99, 0.99, 0.5, 0.5]))
    plain = run(CONFIG)
    # the late part starts with the second chunk: the schedule reads the runner's update
    # counter, not the chunk's, so a run in chunks (or resumed) switches where a whole one does
    switched = run(config, chunks=(start, UPDATES - start))
    for name in ("episode_return", "value_loss"):
        np.testing.assert_allclose(plain[name][:start], switched[name][:start], rtol=1e-6)
    # from the late part on, every step costs 0.5 instead of 0.01
    assert (switched["episode_return"][start:] < plain["episode_return"][start:] - 0.5).all()


def test_late_step_penalty_needs_a_step_penalty_in_the_params():
    with pytest.raises(NormrlError, match="Corridor's parameters have no reward step penalty"):
        PPO(late(late_step_penalty=0.1), Corridor(), Corridor().default_params())


@pytest.mark.parametrize("changes, message", [
    (dict(late_fraction=0.2), "--late-fraction needs --late-gamma or --late-step-penalty"),
    (dict(late_gamma=0.9), "--late-gamma needs --late-fraction > 0"),
    (dict(late_step_penalty=0.1), "--late-step-penalty needs --late-fraction > 0"),
    (dict(late_fraction=1.5, late_gamma=0.9), "--late-fraction must be a fraction"),
    (dict(late_fraction=0.2, late_gamma=0.0), "--late-gamma must be a discount in"),
    (dict(late_fraction=0.2, late_step_penalty=float("inf")), "--late-step-penalty must be"),
])
def test_a_late_part_that_changes_nothing_or_is_out_of_range_is_refused(changes, message):
    with pytest.raises(NormrlError, match=message):
        dataclasses.replace(CONFIG, **changes).validate()


def test_the_late_settings_are_recorded_and_read_back():
    config = late(late_gamma=0.95, late_step_penalty=0.01)
    assert config_from_json(config.to_json(), "run", "the config") == config
    assert config_from_json(CONFIG.to_json(), "run", "the config").late_gamma is None
    with pytest.raises(NormrlError, match="'late_gamma' must be a number or null"):
        config_from_json(dict(config.to_json(), late_gamma="0.9"), "run", "the config")


def test_the_multi_agent_trainer_refuses_a_late_part():
    with pytest.raises(NormrlError, match="--late-fraction is for single-agent training"):
        IPPO(late(late_gamma=0.9), None, None)


def test_the_cli_refuses_a_late_part_in_one_line(tmp_path, capsys):
    from normrl.cli import main

    status = main(["train", "--late-gamma", "0.9", "--out", str(tmp_path / "run")])
    captured = capsys.readouterr()
    assert status == 2 and captured.out == ""
    assert captured.err.splitlines() == [
        "normrl: error: --late-gamma needs --late-fraction > 0 (the part of training it "
        "applies to)"]
    assert not (tmp_path / "run").exists()
