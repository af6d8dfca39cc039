"""The market as a PettingZoo ParallelEnv: the official API test, spaces and rendering."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pettingzoo")

from pettingzoo.test import parallel_api_test

from normrl.adapters.pettingzoo import parallel_env


@pytest.mark.parametrize("view", ["standard", "abstract"])
def test_parallel_api(view):
    env = parallel_env("Market-v0", items=3, view=view, max_steps=200)
    parallel_api_test(env, num_cycles=300)


def test_spaces_rewards_and_render():
    env = parallel_env("Market-v0", items=3, render_mode="rgb_array", reward="transitions")
    assert env.possible_agents == ["robby", "kobby"]
    assert env.action_space("robby").n == 8 and env.action_space("kobby").n == 7
    observations, infos = env.reset(seed=1)
    assert set(observations) == {"robby", "kobby"}
    assert observations["kobby"].shape == env.observation_space("kobby").shape
    assert infos["robby"]["ns"].tolist() == [0] * 5
    _, rewards, terminations, truncations, _ = env.step({"robby": 4, "kobby": 4})
    assert rewards == pytest.approx({"robby": -1e-4, "kobby": -1e-4})
    assert not any(terminations.values()) and not any(truncations.values())
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3


def test_episode_ends_for_both_at_the_time_limit():
    env = parallel_env("Market-v0", items=3, max_steps=3)
    env.reset(seed=0)
    for _ in range(3):
        _, _, _, truncations, _ = env.step({a: 4 for a in env.agents})
    assert truncations == {"robby": True, "kobby": True} and env.agents == []


def test_single_agent_worlds_are_refused():
    with pytest.raises(ValueError, match="not a multi-agent"):
        parallel_env("Store-v0")
