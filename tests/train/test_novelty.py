"""The count-based novelty bonus: a repeated observation is paid less each time, distinct ones
are counted apart, PPO counts every step it takes and adds the bonus to the reward it learns
from (not to the episodes' returns), and bad values are refused."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import normrl
from normrl.errors import NormrlError
from normrl.train import novelty
from normrl.train.config import TrainConfig
from normrl.train.ppo import PPO, init_vmapped
from tests.corridor import DOMAIN, GROUNDING, INSTITUTION, Corridor, labels
from tests.train.test_shielded_ppo import CONFIG


def test_a_repeated_observation_is_paid_less_each_time():
    matrix = novelty.projection(3)
    counts = novelty.init()
    obs = jnp.asarray([[1.0, 0.0, 0.0]])
    paid = []
    for _ in range(4):
        bonus, counts = novelty.update(counts, matrix, obs, 0.5)
        paid.append(float(bonus[0]))
    np.testing.assert_allclose(paid, 0.5 / np.sqrt([1, 2, 3, 4]), rtol=1e-6)
    other = -obs  # every projection changes sign: the opposite bucket, not seen yet
    bonus, counts = novelty.update(counts, matrix, other, 0.5)
    assert float(bonus[0]) == 0.5 and int(counts.sum()) == 5
    # two copies in one batch are both counted before they are paid
    bonus, _ = novelty.update(novelty.init(), matrix, jnp.concatenate([obs, obs]), 1.0)
    np.testing.assert_allclose(bonus, 1 / np.sqrt(2), rtol=1e-6)


def test_ppo_counts_every_step_and_pays_the_bonus_into_its_reward():
    env = normrl.wrap(Corridor(), INSTITUTION, DOMAIN, GROUNDING, labeling=labels)
    trainer = PPO(dataclasses.replace(CONFIG, novelty=0.1).validate(), env, env.make_params())
    runner = jax.tree.map(lambda x: x[0], init_vmapped(trainer, jax.random.split(
        jax.random.key(0), 1)))
    stats = trainer._zero_stats()
    action = jnp.zeros(CONFIG.num_envs, jnp.int32)
    after, _, reward, _, _ = jax.jit(trainer._env_step_costs)(runner, stats, runner.key, action)
    plain = PPO(CONFIG, env, env.make_params())
    _, _, plain_reward, _, _ = jax.jit(plain._env_step_costs)(runner._replace(novelty=()), stats,
                                                              runner.key, action)
    assert int(after.novelty.sum()) == CONFIG.num_envs
    # the environment's reward is kept; the n environments that reached one bucket (its first
    # visits) are each paid 0.1 / sqrt(n)
    visits = (0.1 / np.asarray(reward - plain_reward)) ** 2
    np.testing.assert_allclose(visits, np.round(visits), rtol=1e-4)
    for n in np.unique(np.round(visits)):
        assert (np.round(visits) == n).sum() % n == 0


@pytest.mark.parametrize("value", [-0.1, float("inf")])
def test_a_bad_novelty_is_refused(value):
    with pytest.raises(NormrlError, match="--novelty must be a finite number ≥ 0"):
        TrainConfig(novelty=value).validate()


def test_the_multi_agent_trainer_refuses_the_novelty_bonus():
    from normrl.train.ippo import IPPO

    with pytest.raises(NormrlError, match="--novelty is for single-agent training"):
        IPPO(TrainConfig(novelty=0.01), env=None, env_params=None)
