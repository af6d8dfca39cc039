"""Potential-based shaping from the monitor (Ng, Harada & Russell 1999): its discounted sum over a
terminated episode is -Phi(s0) whatever the path, c = 0 changes nothing, every backend agrees,
a change of c does not recompile, and ``normrl train --potential`` reaches the environment."""

from __future__ import annotations

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import normrl
from normrl.adapters.norm_wrapper import NormWrapper
from normrl.rewards import FAMILIES, RewardParams, at_termination, norm_reward, reward_init
from normrl.semantics.reference import FULFILLED
from normrl.semantics.xp import jax_namespace, numpy_namespace
from tests.corridor import (DOMAIN, GROUNDING, INSTITUTION, LEFT, LENGTH, PAY, RIGHT, TAKE,
                            Corridor, GymCorridor, label, labels, setting_parts)

GAMMA = 0.9
KEY = jax.random.key(0)


def episode_rewards(params, sequence, xp, terminated=True):
    """Rewards (float32[T, A]) along norm states ``sequence[0..T]``, the last step terminating."""
    norm_agents = xp.asarray(np.ones((sequence.shape[1], 2), bool))
    role_agents = xp.asarray(np.ones(2, bool))
    carry, out = reward_init(xp.asarray(sequence[0]), xp), []
    for t in range(1, len(sequence)):
        prev, ns = xp.asarray(sequence[t - 1]), xp.asarray(sequence[t])
        carry, reward, _ = norm_reward(params, carry, prev, ns, norm_agents, role_agents, xp)
        ends = terminated and t == len(sequence) - 1
        out.append(np.asarray(at_termination(params, reward, ns, norm_agents, ends, xp)))
    return np.stack(out)


def params_of(family, num_norms, backend, potential):
    return RewardParams.for_family(family, num_norms, potential=potential, discount=GAMMA,
                                   backend=backend)


@pytest.mark.parametrize("family", FAMILIES)
def test_the_discounted_shaping_of_a_terminated_episode_is_minus_phi_of_its_start(family):
    rng = np.random.default_rng(FAMILIES.index(family))
    for _ in range(5):
        sequence = rng.integers(0, 3, size=(int(rng.integers(2, 12)), 4)).astype(np.int8)
        c = float(rng.uniform(0.5, 3.0))
        runs = {backend: [episode_rewards(params_of(family, 4, backend, p), sequence, xp)
                          for p in (c, 0.0)]
                for backend, xp in (("numpy", numpy_namespace()), ("jax", jax_namespace()))}
        np.testing.assert_array_equal(runs["numpy"][0], runs["jax"][0])  # backends agree
        shaping = runs["jax"][0] - runs["jax"][1]
        discounts = GAMMA ** np.arange(len(shaping))
        phi_start = c * np.mean(sequence[0] == FULFILLED)
        np.testing.assert_allclose(discounts @ shaping, -phi_start, atol=1e-5)
        # a time limit bootstraps: the episode keeps discount^T * Phi of where it stopped
        cut = episode_rewards(params_of(family, 4, "numpy", c), sequence, numpy_namespace(),
                              terminated=False)
        cut -= runs["numpy"][1]
        phi_end = c * np.mean(sequence[-1] == FULFILLED)
        np.testing.assert_allclose(discounts @ cut, GAMMA ** len(cut) * phi_end - phi_start,
                                   atol=1e-5)


def test_a_zero_potential_changes_no_reward_bit():
    sequence = np.random.default_rng(1).integers(0, 3, size=(9, 3)).astype(np.int8)
    for family in FAMILIES:
        full = params_of(family, 3, "jax", 0.0)._replace(discount=jnp.float32(0.37))
        without = RewardParams(*full[:4])  # the four fields of the rewards before the potential
        np.testing.assert_array_equal(episode_rewards(full, sequence, jax_namespace()),
                                      episode_rewards(without, sequence, jax_namespace()))


ADHERENT = [LEFT] * LENGTH + [TAKE] + [RIGHT] * LENGTH + [PAY]


def functional_rewards(env, step, potential):
    params = env.make_params()
    params = params.replace(reward=params.reward._replace(potential=jnp.float32(potential),
                                                          discount=jnp.float32(GAMMA)))
    _, state = env.reset(KEY, params)
    rewards, terminated = [], False
    for action in ADHERENT:
        _, state, reward, terminated, _, _ = step(KEY, state, jnp.int32(action), params)
        rewards.append(float(reward))
    assert bool(terminated)
    return np.asarray(rewards, np.float32)


def wrapper_rewards(potential, backend):
    params = RewardParams.for_family("adherence", len(INSTITUTION.norms), potential=potential,
                                     discount=GAMMA, backend="numpy")
    env = NormWrapper(GymCorridor(), *setting_parts(), labeling=label, backend=backend,
                             reward_params=params)
    env.reset(seed=0)
    rewards, terminated = [], False
    for action in ADHERENT:
        _, reward, terminated, _, info = env.step(action)
        rewards.append(reward)
        assert info["norm_reward"] == pytest.approx(reward)
    assert terminated
    return np.asarray(rewards, np.float32)


def vector_rewards(potential, backend, num_envs=2):
    from gymnasium.vector import AutoresetMode, SyncVectorEnv

    from normrl.adapters.norm_vector_wrapper import NormVectorWrapper

    params = RewardParams.for_family("adherence", len(INSTITUTION.norms), potential=potential,
                                     discount=GAMMA, backend="numpy")
    envs = SyncVectorEnv([GymCorridor] * num_envs, autoreset_mode=AutoresetMode.DISABLED)
    env = NormVectorWrapper(envs, *setting_parts(), backend=backend, reward_params=params,
                            labeling=lambda obs, actions, infos, env: [
                                label(o, a, {}, env) for o, a in zip(obs, actions)])
    env.reset(seed=0)
    rewards, terminated = [], None
    for action in ADHERENT:
        _, reward, terminated, _, info = env.step(np.full(num_envs, action))
        rewards.append(reward)
        np.testing.assert_array_equal(info["norm_reward"], reward)
    assert terminated.all()
    return np.asarray(rewards, np.float32).T


def test_every_backend_pays_the_same_shaping_and_a_new_c_does_not_recompile():
    env = normrl.wrap(Corridor(), INSTITUTION, DOMAIN, GROUNDING, labeling=labels)
    chex.clear_trace_counter()
    step = jax.jit(chex.assert_max_traces(env.step, n=1))
    shaped, plain = (functional_rewards(env, step, c) for c in (1.5, 0.0))
    assert (shaped > plain).any() and shaped[-1] < plain[-1]  # paid on the way, taken back
    for backend in ("numpy", "jax"):
        np.testing.assert_allclose(wrapper_rewards(1.5, backend), shaped, atol=1e-6)
        for rewards in vector_rewards(1.5, backend):
            np.testing.assert_allclose(rewards, shaped, atol=1e-6)
    discounts = GAMMA ** np.arange(len(plain))
    np.testing.assert_allclose(discounts @ (shaped - plain), 0.0, atol=1e-5)  # Phi(s0) = 0


def test_normrl_train_potential_reaches_the_environment_and_is_refused_below_zero(capsys, tmp_path):
    from normrl.cli import build_parser, main
    from normrl.errors import EXIT_BAD_INPUT
    from normrl.train.config import config_from_args
    from normrl.train.trainer import make_env

    args = build_parser().parse_args(["train", "--env", "tests.corridor:make_corridor",
                                      "--potential", "0.5", "--gamma", "0.75"])
    config = config_from_args(args)
    _, params = make_env(config)
    assert (float(params.reward.potential), float(params.reward.discount)) == (0.5, 0.75)
    assert config.to_json()["potential"] == 0.5  # what config.json and the checkpoint record
    for bad in ("-1", "nan", "inf"):  # refused by the config, before anything is written
        assert main(["train", "--potential", bad, "--out", str(tmp_path)]) == EXIT_BAD_INPUT
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "--potential must be a finite number" in err[0]
    with pytest.raises(SystemExit) as exit_info:  # not a number: refused by the parser
        main(["train", "--potential", "abc", "--out", str(tmp_path)])
    assert exit_info.value.code == EXIT_BAD_INPUT
    assert "argument --potential: invalid float value: 'abc'" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())
