"""PPO trains a wrapped plain JAX environment from Python, and reaches one by module:factory."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from normrl.envs.registry import make
from normrl.errors import NormrlError
from normrl.train import TrainConfig, train


def test_ppo_learns_the_wrapped_corridor_from_python():
    env, params = make("tests.corridor:make_corridor", reward="stop_after_violation",
                       max_steps=30)  # a registry call with options the factory names
    config = dataclasses.replace(TrainConfig(), num_envs=32, num_steps=32, minibatch_size=256,
                                 total_steps=32 * 32 * 40, lr=3e-3, hidden=(32,))
    _, metrics = train(env, params, config, seeds=1)
    adherence = np.asarray(metrics["adherence_rate"])[0]
    assert adherence[:3].mean() < 0.5 and adherence[-5:].mean() > 0.9
    assert np.asarray(metrics["norm_fulfilled"]).shape[-1] == 3


def test_a_bad_module_path_is_one_error():
    with pytest.raises(NormrlError, match="cannot import module 'no_such_module'"):
        make("no_such_module:factory")
    with pytest.raises(NormrlError, match="has no function 'nothing'"):
        make("tests.corridor:nothing")
