"""bfloat16 matmuls in training, and the unbatched path of a one-seed run."""

from __future__ import annotations

import argparse
import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from toy_env import Corridor

from normrl.train.config import TrainConfig, add_dataclass_arguments, config_from_args
from normrl.train.networks import actor_critic, bf16_matmul, init_actor_critic
from normrl.train.ppo import PPO, init_vmapped, over_seeds, train_chunk_vmapped

CONFIG = TrainConfig(preset="none", num_envs=16, num_steps=32, minibatch_size=128, epochs=4,
                     lr=3e-3, hidden=(32,), total_steps=16 * 32 * 40, entropy=1e-2)


def test_bf16_matmul_gradients_match_float32():
    kx, kw, kg = jax.random.split(jax.random.PRNGKey(0), 3)
    x = jax.random.normal(kx, (256, 48))
    w = jax.random.normal(kw, (48, 32)) / 7
    cotangent = jax.random.normal(kg, (256, 32))
    exact = jax.vjp(jnp.dot, x, w)[1](cotangent)
    value, pullback = jax.vjp(bf16_matmul, x, w)
    np.testing.assert_allclose(value, x @ w, rtol=0.05, atol=0.05)
    for approx, reference in zip(pullback(cotangent), exact):
        assert approx.dtype == jnp.float32
        error = np.linalg.norm(approx - reference) / np.linalg.norm(reference)
        assert 0 < error < 1e-2  # rounded to bf16, yet within 1 %


def test_bf16_actor_critic_is_close_to_float32_on_any_rank():
    params = init_actor_critic(jax.random.PRNGKey(1), 10, 4, (64, 64))
    obs = jax.random.normal(jax.random.PRNGKey(2), (3, 5, 10))
    logits32, value32 = actor_critic(params, obs)
    logits16, value16 = actor_critic(params, obs, "bfloat16")
    assert logits16.shape == (3, 5, 4) and value16.shape == (3, 5)
    np.testing.assert_allclose(logits16, logits32, atol=2e-2)
    np.testing.assert_allclose(value16, value32, atol=5e-2)


def test_ppo_learns_the_corridor_in_bfloat16():
    env = Corridor()
    config = dataclasses.replace(CONFIG, precision="bfloat16")
    trainer = PPO(config, env, env.default_params())
    runners = init_vmapped(trainer, jax.random.split(jax.random.key(0), 2))
    _, metrics = train_chunk_vmapped(trainer, runners, config.num_updates)
    adherence = np.asarray(metrics["adherence_rate"])
    assert adherence[:, 0].mean() < 0.3
    assert (adherence[:, -5:].mean(axis=1) > 0.9).all()


def test_one_seed_runs_unbatched_and_equals_the_vmapped_program():
    env = Corridor()
    config = dataclasses.replace(CONFIG, total_steps=16 * 32 * 3)
    trainer = PPO(config, env, env.default_params())
    keys = jax.random.split(jax.random.key(3), 1)
    runners = init_vmapped(trainer, keys)
    ours, ours_metrics = train_chunk_vmapped(trainer, runners, 3)
    vmapped, vmapped_metrics = jax.jit(jax.vmap(lambda r: trainer.train_chunk(r, 3)))(runners)
    assert np.asarray(ours_metrics["episode_return"]).shape == (1, 3)
    np.testing.assert_allclose(ours_metrics["episode_return"], vmapped_metrics["episode_return"],
                               rtol=1e-4, atol=1e-5)
    for a, b in zip(jax.tree.leaves(ours.params), jax.tree.leaves(vmapped.params)):
        np.testing.assert_allclose(a, b, rtol=1e-3, atol=1e-5)
    # and the program really is unbatched: no dot in it has a batch dimension
    text = train_chunk_vmapped.lower(trainer, runners, 1).as_text()
    dots = [line for line in text.splitlines() if "stablehlo.dot_general" in line]
    assert dots and not any("batching_dims" in line for line in dots)
    vmapped_text = jax.jit(jax.vmap(lambda r: trainer.train_chunk(r, 1))).lower(runners).as_text()
    assert any("stablehlo.dot_general" in line and "batching_dims" in line
               for line in vmapped_text.splitlines())


def test_over_seeds_keeps_the_seed_axis():
    out = over_seeds(lambda a, b: {"sum": a + b}, jnp.ones((1, 3)), jnp.ones((1, 3)))
    assert out["sum"].shape == (1, 3)
    out = over_seeds(lambda a: a * 2, jnp.arange(6.0).reshape(2, 3))
    np.testing.assert_array_equal(out, np.arange(6.0).reshape(2, 3) * 2)


def test_precision_is_a_cli_flag_and_is_checked(capsys):
    parser = argparse.ArgumentParser()
    add_dataclass_arguments(parser, TrainConfig)
    assert config_from_args(parser.parse_args(["--precision", "bfloat16"])).precision == "bfloat16"
    assert config_from_args(parser.parse_args([])).precision == "auto"
    with pytest.raises(SystemExit):
        parser.parse_args(["--precision", "float16"])
    assert "invalid choice: 'float16'" in capsys.readouterr().err


def test_auto_precision_is_resolved_and_recorded(tmp_path, monkeypatch):
    from normrl.train import networks
    from normrl.train.run import run_training

    for native, expected in ((True, "bfloat16"), (False, "float32")):
        monkeypatch.setattr(networks, "native_bf16", lambda native=native: native)
        config = TrainConfig(env="Store3-v0", preset="none", seeds=1, total_steps=2 * 8 * 16,
                             num_envs=8, num_steps=16, minibatch_size=64, epochs=1,
                             hidden=(16,), out=str(tmp_path / expected), log_every=1)
        result = run_training(config, progress=False)
        assert result.summary["config"]["precision"] == expected
