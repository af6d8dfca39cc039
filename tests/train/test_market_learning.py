"""Independent PPO learns the market (buyer and seller, Market-v0) within a small budget.

The setting of docs/multi_agent.md's measured table: 3 items, abstract view, `transitions`,
100-step episodes, the fast preset with 64 environments x 32 steps, minibatch 512, hidden
(64, 64), reset_ratio 4. Measured on the 2-core machine (2026-12-18, 2 seeds, 500k steps per
seed, in 8 chunks): joint adherence per chunk 0.00, 0.00, 0.02, 0.14, 0.30, 0.47, 0.49, 0.52
(seed 0) and 0.00, 0.00, 0.01, 0.10, 0.33, 0.45, 0.61, 0.64 (seed 1); untrained, no episode
adheres. The threshold, 0.3 in the last chunk, sits below both trials' last chunks and above
where either stood at 5/8 of the budget (0.30, 0.33 after 312k steps).
"""

from __future__ import annotations

import pytest

STEPS = 500_000
THRESHOLD = 0.3


@pytest.mark.slow  # 500k steps of two networks: about a minute on 2 cores
def test_ippo_learns_the_market_within_a_small_budget():
    from normrl.envs.market.make import make_market
    from normrl.train.config import TrainConfig, with_preset
    from normrl.train.ippo import train_seeds

    given = dict(env="Market-v0", institution="market", view="abstract", reward="transitions",
                 num_envs=64, num_steps=32, minibatch_size=512, hidden=(64, 64), max_steps=100,
                 total_steps=STEPS)
    config = with_preset(TrainConfig(**given), set(given)).resolved().validate()
    env, params = make_market(institution="market", items=3, view="abstract",
                              reward="transitions", max_steps=100)
    _, metrics = train_seeds(config, env, params, seeds=1, chunks=8, reset_ratio=4)
    adherence = metrics["adherence_rate"][:, 0]
    assert adherence[0] < 0.05  # the untrained pair almost never adheres
    assert metrics["episodes"][-1, 0] > 500  # the last chunk's rate is over many episodes
    assert adherence[-1] >= THRESHOLD, adherence.tolist()
