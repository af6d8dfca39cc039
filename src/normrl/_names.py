"""Names the environments, the rewards, the training config and the CLI share, defined once
here, where importing them loads no JAX (the CLI builds its argparse choices from them)."""

from __future__ import annotations

from typing import Literal, get_args

View = Literal["standard", "abstract"]
VIEWS: tuple[View, ...] = get_args(View)

RewardFamily = Literal["adherence", "transitions", "stop_after_violation",
                       "restart_after_violation"]
REWARD_FAMILIES: tuple[RewardFamily, ...] = get_args(RewardFamily)

# the 13 item types of Store-v0 (and of the market); Store3-v0 has the first three
ITEMS_13 = ("battery", "drill", "ax", "screwdriver", "hammer", "wrench", "pliers", "tape",
            "glue", "nails", "ladder", "rope", "flashlight")
