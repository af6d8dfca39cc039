"""The market's state and parameters (JAX pytrees) and its fixed vocabulary.

The market is the store with a second robot: the vocabulary extends the store's, and every
per-agent field carries a leading agent axis A = 2 (Robby, then Kobby). The norms are the
wrapper's (:func:`normrl.wrap`): neither holds a monitor or a grounding draw.
"""

from __future__ import annotations

import chex
import jax

from normrl.envs.store.types import BEHAVIORS as STORE_BEHAVIORS
from normrl.envs.store.types import FIXED_OBJECTS as STORE_FIXED
from normrl.envs.store.types import MOVEMENT
from normrl.grounding import GroundingMasks

BUYER, SELLER = "robby", "kobby"
AGENTS = (BUYER, SELLER)
ROBBY, KOBBY = range(len(AGENTS))
# ``bump`` is never chosen: the dynamics sets it when a robot's move is blocked by another
# robot, so that norms (the Courtesy institution's mustNot) can speak about running into others
BEHAVIORS = STORE_BEHAVIORS + ("accept", "decline", "bump")
(FORWARD, BACKWARD, LEFT, RIGHT, WAIT, PICK, TRANSFER, OPEN_DOOR, ACCEPT, DECLINE,
 BUMP) = range(len(BEHAVIORS))
INVOLUNTARY = (BUMP,)  # in ``can`` (a role may be grounded to it) but never an action
# the robots are objects too, so each one's rays see the other (and norms may target them)
FIXED_OBJECTS = STORE_FIXED + AGENTS
CAN = {BUYER: STORE_BEHAVIORS + ("bump",),
       SELLER: tuple(BEHAVIORS[b] for b in MOVEMENT) + ("accept", "decline", "bump")}

__all__ = [
    "ACCEPT",
    "AGENTS",
    "BEHAVIORS",
    "BUMP",
    "CAN",
    "DECLINE",
    "FIXED_OBJECTS",
    "INVOLUNTARY",
    "KOBBY",
    "MOVEMENT",
    "ROBBY",
    "MarketParams",
    "MarketState",
]


@chex.dataclass(frozen=True)
class MarketParams:
    """Everything an episode may vary without recompiling."""

    masks: GroundingMasks  # the grounding the observation and the abstract actions read
    max_steps: jax.Array  # int32: time limit (truncation)
    transfer_range: jax.Array  # int32: Chebyshev radius around the register where transfer works
    near_radius: jax.Array  # int32
    accept_range: jax.Array  # int32: Chebyshev radius from the seller to a payer it can take from


@chex.dataclass(frozen=True)
class MarketState:
    pos: jax.Array  # int32[A, 2] (y, x)
    heading: jax.Array  # int32[A] in 0..7
    item_cell: jax.Array  # int32[I, 2]: shelf cell of each item, (-1, -1) while held
    held: jax.Array  # int32: Robby's held item, -1 for none (Kobby never holds one)
    door_open: jax.Array  # bool
    motion: jax.Array  # int32[A, 2]
    executed: jax.Array  # bool[A, B]: behaviors executed so far in this episode
    last: jax.Array  # int32[A]: behavior executed in the last step, -1 if none
    t: jax.Array  # int32
