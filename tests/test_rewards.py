"""Norm reward families (docs/semantics.md §5) on hand-made norm-state sequences."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from normrl.rewards import FAMILIES, RewardParams, norm_reward, reward_init

N, F, V = 0, 1, 2
PENALTY = 1e-4


def rollout(family, sequence, norm_agents=None, role_agents=None, **kwargs):
    """Rewards (float[T, A]) and done flags along a sequence of norm-state vectors."""
    sequence = jnp.asarray(sequence, dtype=jnp.int8)
    num_norms = sequence.shape[1]
    norm_agents = jnp.ones((num_norms, 1), bool) if norm_agents is None else jnp.asarray(norm_agents)
    role_agents = jnp.ones(norm_agents.shape[1], bool) if role_agents is None else jnp.asarray(role_agents)
    params = RewardParams.for_family(family, num_norms, **kwargs)
    empty = jnp.zeros(num_norms, jnp.int8)

    @jax.jit
    def run(sequence):
        def body(carry, ns):
            reward_carry, prev = carry
            reward_carry, reward, done = norm_reward(params, reward_carry, prev, ns, norm_agents,
                                                     role_agents)
            return (reward_carry, ns), (reward, done)
        return jax.lax.scan(body, (reward_init(empty), empty), sequence)[1]

    rewards, done = run(sequence)
    return np.asarray(rewards), np.asarray(done)


def test_adherence_pays_once_at_first_adherence():
    rewards, done = rollout("adherence", [[N, N], [F, N], [F, F], [F, F]])
    np.testing.assert_allclose(rewards[:, 0], [-PENALTY, -PENALTY, 1 - PENALTY, -PENALTY])
    assert done.tolist() == [False, False, True, True]


def test_transitions_default_table():
    rewards, done = rollout("transitions", [[N, N], [F, N], [F, V], [F, V]])
    np.testing.assert_allclose(rewards[:, 0], [-PENALTY, 0.5 - PENALTY, -0.5 - PENALTY, -PENALTY])
    assert not done.any()


def test_transitions_custom_table():
    table = np.zeros((3, 3))
    table[N, F] = 2.0
    table[F, F] = 0.25
    rewards, _ = rollout("transitions", [[N], [F], [F]], table=table, adherence_reward=0.0)
    np.testing.assert_allclose(rewards[:, 0], [-PENALTY, 2 - PENALTY, 0.25 - PENALTY])


@pytest.mark.parametrize("family", ["stop_after_violation", "restart_after_violation"])
def test_shaping_stops_after_a_violation(family):
    sequence = [[N, N, N], [F, N, N], [F, V, N], [F, V, F]]
    rewards, done = rollout(family, sequence)
    np.testing.assert_allclose(rewards[:, 0], [-PENALTY, 1 / 3 - PENALTY, -PENALTY, -PENALTY],
                               rtol=1e-6)
    restart = family == "restart_after_violation"
    assert done.tolist() == [False, False, restart, restart]


def test_shaping_full_episode_sums_to_almost_two():
    sequence = [[N, N], [F, N], [F, F]]
    rewards, done = rollout("stop_after_violation", sequence)
    assert rewards[:, 0].sum() == pytest.approx(2.0 - 3 * PENALTY, rel=1e-6)
    assert done.tolist() == [False, False, True]


def test_multi_agent_rewards_follow_roles():
    # norm 0 regulates agent 0 (buyer); norm 1 both (an equals across roles); agent 2 has no role
    norm_agents = [[True, False, False], [True, True, False]]
    role_agents = [True, True, False]
    rewards, _ = rollout("stop_after_violation", [[N, N], [F, N], [F, F]], norm_agents, role_agents)
    np.testing.assert_allclose(rewards[1], [0.5 - PENALTY, -PENALTY, -PENALTY], rtol=1e-6)
    np.testing.assert_allclose(rewards[2], [1.5 - PENALTY, 1.5 - PENALTY, -PENALTY], rtol=1e-6)


def test_family_is_data_a_batch_can_mix_families():
    sequence = jnp.asarray([[N], [V]], jnp.int8)
    params = jax.tree.map(lambda *x: jnp.stack(x), *[RewardParams.for_family(f, 1) for f in FAMILIES])

    def done_at_violation(p):
        carry = reward_init(jnp.zeros(1, jnp.int8))
        _, _, done = norm_reward(p, carry, sequence[0], sequence[1], jnp.ones((1, 1), bool),
                                 jnp.ones(1, bool))
        return done

    assert jax.vmap(done_at_violation)(params).tolist() == [False, False, False, True]


def test_unknown_family_is_refused():
    with pytest.raises(ValueError, match="unknown reward family 'adherance'"):
        RewardParams.for_family("adherance", 3)
