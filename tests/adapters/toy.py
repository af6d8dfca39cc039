"""A toy corridor with known labels: the Store's norms on a line of five cells.

Cell 1 holds the battery, cell 3 the register. Actions: 0 left, 1 right, 2 pick, 3 pay.
The labels are exact by construction, so the tests can compare the wrapper's norm states
with ``normrl verify`` on what it recorded.
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium
import numpy as np
from gymnasium import spaces

import normrl

ACTIONS = ("left", "right", "pick", "transfer")
PLACES = {1: "battery", 3: "register"}

DOMAIN = """
domain: corridor
agents: [robby]
behaviors: [left, right, pick, transfer]
objects: [battery, register]
can: {robby: [left, right, pick, transfer]}
"""
GROUNDING = {"roles": {"Buyer": "robby"}, "acts": {"GetGoods": "pick", "Pay": "transfer"},
             "arts": {"Goods": "battery", "PayPlace": "register"}}
INSTITUTION = """
institution: StoreBasic
roles: [Buyer]
acts: [GetGoods, Pay]
arts: [Goods, PayPlace]
norms:
  - mustUse(Buyer, GetGoods, Goods)
  - mustAt(Buyer, Pay, PayPlace)
  - before((Buyer, GetGoods, Goods), (Buyer, Pay, PayPlace))
"""


def setting_parts() -> tuple[Any, Any, Any]:
    from normrl.domain import parse_domain

    return (normrl.parse_institution(INSTITUTION), parse_domain(DOMAIN),
            normrl.Grounding.from_dict(GROUNDING))


class Corridor(gymnasium.Env):
    metadata: ClassVar[dict[str, Any]] = {"render_modes": []}

    def __init__(self, length: int = 5, max_steps: int = 30):
        self.length, self.max_steps = length, max_steps
        self.observation_space = spaces.Box(0.0, 1.0, shape=(length,), dtype=np.float32)
        self.action_space = spaces.Discrete(len(ACTIONS))
        self.pos = 0
        self.t = 0

    def _obs(self) -> np.ndarray:
        return np.eye(self.length, dtype=np.float32)[self.pos]

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.pos = int(self.np_random.integers(self.length))
        self.t = 0
        return self._obs(), {}

    def step(self, action):
        action = int(action)
        if action == 0:
            self.pos = max(self.pos - 1, 0)
        elif action == 1:
            self.pos = min(self.pos + 1, self.length - 1)
        self.t += 1
        return self._obs(), 0.0, False, self.t >= self.max_steps, {"pos": self.pos}


def label(obs: np.ndarray, action: Any, info: dict, env: gymnasium.Env) -> dict:
    """The true atoms of the step: the action, where it was done, what it used."""
    behavior = ACTIONS[int(action)]
    pos = int(np.argmax(obs))
    atoms: dict[str, list] = {"active": [("robby", behavior)]}
    place = PLACES.get(pos)
    if place is not None:
        atoms["at"] = [("robby", place)]
        if (behavior, place) in (("pick", "battery"), ("transfer", "register")):
            atoms["used"] = [("robby", behavior, place)]
    elif behavior == "pick":
        atoms["used"] = []
    return atoms
