"""RLlib multi-agent PPO on the market, on a one-CPU local Ray cluster (skipped without Ray)."""

from __future__ import annotations

import sys

import pytest


@pytest.mark.slow
# Ray starts its processes with subprocess (fork + exec at once), not a bare fork of JAX
@pytest.mark.filterwarnings("ignore:os.fork\\(\\) was called:RuntimeWarning")
def test_multi_agent_ppo_on_a_local_ray_cluster():
    pytest.importorskip("pettingzoo")
    pytest.importorskip("torch")
    pytest.importorskip("ray.rllib")
    from normrl.adapters.rllib import market_ppo_config, train_market

    small = {"env_config": {"items": 3, "max_steps": 100}, "train_batch_size": 400,
             "minibatch_size": 100, "num_epochs": 2, "hidden": (32, 32)}
    config = market_ppo_config(**small)
    assert set(config.policies) == {"robby", "kobby"}
    assert config.policy_mapping_fn("kobby", None) == "kobby"

    rows = train_market(iterations=2, seed=0, num_cpus=1, **small)
    assert [row["iteration"] for row in rows] == [1, 2]
    # 100-step episodes in 400-step batches: both iterations end episodes and report them
    for row in rows:
        assert set(row["return_mean"]) == {"robby", "kobby"}
        assert 0.0 <= row["adherence"] <= 1.0
    assert 0 < rows[0]["env_steps_sampled"] < rows[1]["env_steps_sampled"]
    assert rows[1]["episodes"] >= 4


def test_without_ray_the_error_says_what_to_install(monkeypatch):
    from normrl.adapters import rllib

    # a None entry makes `import ray` fail as if Ray were not installed
    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(ImportError, match=r'pip install "normrl\[rllib\]"'):
        rllib.market_ppo_config()
    with pytest.raises(ImportError, match="normrl\\[rllib\\]"):
        rllib.train_market(1)
