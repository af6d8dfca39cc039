"""The step in which a norm turns v, family by family, as docs/rewards.md states it:
``stop_after_violation`` and ``restart_after_violation`` give no shaping reward in it, while
``transitions`` still counts every norm's entry of its table (semantics.md §5: the reward is
the sum over norms of each norm's ``F_norm``)."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest

from normrl.rewards import RewardParams, norm_reward, reward_init

N, F, V = 0, 1, 2
PENALTY = 1e-4


def violation_step_reward(family: str) -> float:
    """Three neutral norms; in one step two become fulfilled and the third violated."""
    before, after = jnp.zeros(3, jnp.int8), jnp.asarray([F, F, V], jnp.int8)
    params = RewardParams.for_family(family, 3)
    _, reward, _ = norm_reward(params, reward_init(before), before, after,
                               jnp.ones((3, 1), bool), jnp.ones(1, bool))
    return float(np.asarray(reward)[0])


@pytest.mark.parametrize("family", ["stop_after_violation", "restart_after_violation"])
def test_the_stopping_families_give_no_shaping_in_the_violation_step(family):
    assert violation_step_reward(family) == pytest.approx(-PENALTY)


def test_transitions_counts_the_other_norms_in_the_violation_step():
    assert violation_step_reward("transitions") == pytest.approx(2 / 3 - 1 / 3 - PENALTY)


def test_the_docs_say_so(root):
    text = " ".join((root / "docs" / "rewards.md").read_text().split())
    assert ("`stop_after_violation` and `restart_after_violation` give no shaping reward"
            in text)
    assert "`transitions` counts every norm's table entry in that step too" in text
    assert "the shaping families give no shaping reward" not in text
