"""NormParallelWrapper: norms on a PettingZoo ParallelEnv normrl did not write, on both
backends, through PettingZoo's own API test."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

pytest.importorskip("pettingzoo")

from gymnasium import spaces
from pettingzoo import ParallelEnv
from pettingzoo.test import parallel_api_test

import normrl
from normrl.adapters.norm_core import LabelingError
from normrl.adapters.pettingzoo_wrapper import NormParallelWrapper
from normrl.domain import parse_domain

ACTIONS = ("wait", "pick", "pay", "take")
DOMAIN = parse_domain("""
domain: pair
agents: [robby, kobby]
behaviors: [wait, pick, pay, take]
objects: [battery, register]
can: {robby: [wait, pick, pay], kobby: [wait, take]}
""")
INSTITUTION = normrl.parse_institution("""
institution: Pair
roles: [Buyer, Seller]
acts: [GetGoods, Pay, Receive]
arts: [Goods, PayPlace]
norms:
  - mustUse(Buyer, GetGoods, Goods)
  - before((Buyer, Pay, PayPlace), (Seller, Receive, PayPlace))
""")
GROUNDING = {"roles": {"Buyer": "robby", "Seller": "kobby"},
             "acts": {"GetGoods": "pick", "Pay": "pay", "Receive": "take"},
             "arts": {"Goods": "battery", "PayPlace": "register"}}


class Pair(ParallelEnv):
    metadata = {"name": "pair_v0"}  # noqa: RUF012 - PettingZoo's convention

    def __init__(self, max_steps: int = 12):
        self.possible_agents = ["buyer", "seller"]
        self.max_steps = max_steps
        self.agents: list[str] = []
        self._observation = spaces.Box(0.0, 1.0, shape=(1,), dtype=np.float32)
        self._actions = {"buyer": spaces.Discrete(3), "seller": spaces.Discrete(2)}

    def observation_space(self, agent):
        return self._observation

    def action_space(self, agent):
        return self._actions[agent]

    def _obs(self):
        return {a: np.array([self.t / self.max_steps], np.float32) for a in self.agents}

    def reset(self, seed=None, options=None):
        self.agents, self.t = list(self.possible_agents), 0
        return self._obs(), {a: {} for a in self.agents}

    def step(self, actions):
        self.t += 1
        done = self.t >= self.max_steps
        obs = self._obs()
        agents = list(self.agents)
        if done:
            self.agents = []
        return (obs, {a: 0.0 for a in agents}, {a: False for a in agents},
                {a: done for a in agents}, {a: {} for a in agents})


def label(observations, actions, infos, env) -> dict[str, Any]:
    buyer = ACTIONS[int(actions.get("buyer", 0))]
    seller = "take" if int(actions.get("seller", 0)) else "wait"
    atoms = {"active": [("robby", buyer), ("kobby", seller)], "used": []}
    if buyer == "pick":
        atoms["used"].append(("robby", "pick", "battery"))
    if buyer == "pay":
        atoms["used"].append(("robby", "pay", "register"))
    return atoms


def wrapped(**kwargs) -> NormParallelWrapper:
    return NormParallelWrapper(Pair(), INSTITUTION, DOMAIN, GROUNDING, labeling=label,
                               agents={"buyer": "robby", "seller": "kobby"}, **kwargs)


def test_api():
    parallel_api_test(wrapped(reward="transitions", terminate_on_adherence=False),
                      num_cycles=50)


def test_numpy_and_jax_agree_and_rewards_go_to_each_norms_agents():
    envs = {b: wrapped(reward="transitions", terminate_on_adherence=False, backend=b)
            for b in ("numpy", "jax")}
    rng = np.random.default_rng(0)
    for episode in range(5):
        for env in envs.values():
            env.reset(seed=episode)
        for _ in range(12):
            actions = {"buyer": int(rng.integers(3)), "seller": int(rng.integers(2))}
            out = {b: env.step(actions) for b, env in envs.items()}
            for agent in ("buyer", "seller"):
                a, b = out["numpy"], out["jax"]
                assert a[1][agent] == pytest.approx(b[1][agent], abs=1e-7)
                assert a[4][agent]["ns"].tolist() == b[4][agent]["ns"].tolist()
                assert a[2][agent] == b[2][agent]
    env = wrapped(reward="transitions", terminate_on_adherence=False)
    env.reset(seed=0)
    _, rewards, _, _, infos = env.step({"buyer": 1, "seller": 0})  # a right pick: mustUse f
    assert infos["buyer"]["ns_letters"] == "fn"
    # mustUse names only the Buyer: its +1/2 goes to the buyer, the seller gets the penalty
    assert rewards["buyer"] == pytest.approx(0.5 - 1e-4)
    assert rewards["seller"] == pytest.approx(-1e-4)


def test_norms_end_the_episode_for_every_agent_and_bad_labels_are_one_error():
    env = wrapped(reward="restart_after_violation")
    env.reset(seed=0)
    _, _, terminations, _, infos = env.step({"buyer": 0, "seller": 1})  # take before pay: v
    assert all(terminations.values()) and infos["seller"]["cost"] == 1
    with pytest.raises(ValueError, match="not agents of the domain"):
        NormParallelWrapper(Pair(), INSTITUTION, DOMAIN, GROUNDING, labeling=label)
    bad = NormParallelWrapper(Pair(), INSTITUTION, DOMAIN, GROUNDING, agents={
        "buyer": "robby", "seller": "kobby"}, labeling=lambda *a: {"active": [["robby", "x"]]})
    bad.reset(seed=0)
    with pytest.raises(LabelingError, match=r"unknown behavior \"x\""):
        bad.step({"buyer": 0, "seller": 0})


def test_the_potential_follows_each_norms_agents_and_ends_at_zero():
    """Phi (c = 1, discount 0.9) counts for each agent the norms routed to it; the step that
    adheres terminates, so Phi there is 0 and the buyer's discounted shaping sums to 0."""
    from normrl.rewards import RewardParams

    paid = {}
    for backend in ("numpy", "jax"):
        params = RewardParams.for_family("adherence", 2, potential=1.0, discount=0.9,
                                         backend="numpy")
        env = wrapped(reward="adherence", reward_params=params, backend=backend)
        env.reset(seed=0)
        steps = [{"buyer": 1, "seller": 0}, {"buyer": 2, "seller": 0}, {"buyer": 0, "seller": 1}]
        out = [env.step(actions) for actions in steps]
        assert out[-1][4]["buyer"]["ns_letters"] == "ff" and all(out[-1][2].values())
        paid[backend] = np.array([[o[1]["buyer"], o[1]["seller"]] for o in out])
    np.testing.assert_allclose(paid["numpy"], paid["jax"], atol=1e-7)
    shaping = paid["numpy"] + 1e-4 - np.array([[0, 0], [0, 0], [1, 1]])  # less the family's
    np.testing.assert_allclose(shaping[:, 0], [0.9 * 0.5, 0.9 * 0.5 - 0.5, -0.5], atol=1e-6)
    np.testing.assert_allclose(shaping[:, 1], 0.0, atol=1e-6)  # mustUse is the buyer's alone
    assert 0.9 ** np.arange(3) @ shaping[:, 0] == pytest.approx(0.0, abs=1e-6)
