from __future__ import annotations

import dataclasses

import jax
import numpy as np
from toy_env import Corridor

from normrl.train.config import TrainConfig
from normrl.train.ppo import PPO, init_vmapped, train_chunk_vmapped

CONFIG = TrainConfig(preset="none", num_envs=16, num_steps=32, minibatch_size=128, epochs=4,
                     lr=3e-3, hidden=(32,), total_steps=16 * 32 * 40, entropy=1e-2)


def test_ppo_learns_the_corridor_and_seeds_differ():
    env = Corridor()
    trainer = PPO(CONFIG, env, env.default_params())
    runners = init_vmapped(trainer, jax.random.split(jax.random.key(0), 2))
    runners, metrics = train_chunk_vmapped(trainer, runners, CONFIG.num_updates)
    adherence = np.asarray(metrics["adherence_rate"])  # [seeds, updates]
    assert adherence.shape == (2, CONFIG.num_updates)
    assert adherence[:, 0].mean() < 0.3  # the first, random policy rarely pays at the end
    assert (adherence[:, -5:].mean(axis=1) > 0.9).all()
    assert not np.allclose(adherence[0], adherence[1])  # two trials, two seeds


def test_chunked_training_equals_one_run():
    env = Corridor()
    config = dataclasses.replace(CONFIG, total_steps=16 * 32 * 4)
    trainer = PPO(config, env, env.default_params())
    runners = init_vmapped(trainer, jax.random.split(jax.random.key(1), 1))
    whole, whole_metrics = train_chunk_vmapped(trainer, runners, 4)
    part, first = train_chunk_vmapped(trainer, runners, 2)
    part, second = train_chunk_vmapped(trainer, part, 2)
    np.testing.assert_array_equal(np.asarray(whole_metrics["episode_return"]),
                                  np.concatenate([first["episode_return"], second["episode_return"]], 1))
    for a, b in zip(jax.tree.leaves(whole.params), jax.tree.leaves(part.params)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_training_program_calls_no_lapack_kernel():
    """LAPACK kernels (QR of orthogonal init) block inside XLA's CPU thread pool and can
    deadlock a 2-core machine; the compiled init and update must not contain any."""
    env = Corridor()
    trainer = PPO(CONFIG, env, env.default_params())
    key = jax.random.split(jax.random.PRNGKey(0), 1)
    runners = init_vmapped(trainer, key)
    init_text = init_vmapped.lower(trainer, key).as_text()
    update_text = train_chunk_vmapped.lower(trainer, runners, 1).as_text()
    assert "lapack" not in init_text.lower() and "lapack" not in update_text.lower()


def test_annealed_entropy_starts_at_the_bonus_and_ends_sharper():
    env = Corridor()
    strong = dataclasses.replace(CONFIG, entropy=1.0, total_steps=16 * 32 * 30)
    metrics = {}
    for anneal in (False, True):
        config = dataclasses.replace(strong, anneal_entropy=anneal)
        trainer = PPO(config, env, env.default_params())
        runners = init_vmapped(trainer, jax.random.split(jax.random.key(3), 1))
        _, metrics[anneal] = train_chunk_vmapped(trainer, runners, config.num_updates)
    kept, annealed = (np.asarray(metrics[a]["entropy"])[0] for a in (False, True))
    # update 0 uses the full bonus either way; by the end the annealed policy is far sharper
    np.testing.assert_array_equal(kept[0], annealed[0])
    assert annealed[-5:].mean() < 0.5 * kept[-5:].mean()
