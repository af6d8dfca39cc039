"""Experiment 5's settings of ``normrl reproduce``, as data (no JAX import).

``exp5`` is the paper's: two policies by independent PPO. ``exp5-tuned`` goes beyond it
(docs/experiments.md gives both results): one network for both robots, the ``at`` relation
in the observation, the entropy bonus annealed and the learning rate kept constant.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


@dataclass(frozen=True)
class MarketSetting:
    name: str
    label: str
    """What the report's settings table says the setting trains."""
    config: dict[str, Any] = field(default_factory=dict)
    """TrainConfig fields over the preset's."""
    shared: bool = False
    """One network for both robots, told apart by a one-hot of the robot."""
    summary: str = ""
    """How the report's Experiment 5 section introduces a setting beyond the paper."""


MARKET_SETTINGS: dict[str, MarketSetting] = {s.name: s for s in (
    MarketSetting("exp5", "buyer and seller, two policies"),
    MarketSetting("exp5-tuned",
                  "buyer and seller, one shared policy (robot one-hot), at observed, entropy "
                  "annealed, constant learning rate",
                  {"observe_at": True, "anneal_entropy": True, "anneal_lr": False}, shared=True,
                  summary="one network shared by both robots (told apart by a one-hot of the "
                          "robot), `at` observed, the entropy bonus annealed, a constant "
                          "learning rate"),
)}
PAPER_SETTING = "exp5"
