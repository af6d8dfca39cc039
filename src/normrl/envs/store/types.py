"""The store's state and parameters (JAX pytrees) and its fixed vocabulary."""

from __future__ import annotations

import chex
import jax

from normrl._names import ITEMS_13
from normrl.envs.lattice import DIRECTIONS as DIRECTIONS  # where it used to be
from normrl.grounding import GroundingMasks

AGENT = "robby"
BEHAVIORS = ("forward", "backward", "left", "right", "wait", "pick", "transfer", "open_door")
FORWARD, BACKWARD, LEFT, RIGHT, WAIT, PICK, TRANSFER, OPEN_DOOR = range(len(BEHAVIORS))
# the abstract view keeps these behaviors as they are; every other action is an act
MOVEMENT = (FORWARD, BACKWARD, LEFT, RIGHT, WAIT)
ITEMS_3 = ITEMS_13[:3]
FIXED_OBJECTS = ("register", "door")


@chex.dataclass(frozen=True)
class StoreParams:
    """Everything an episode may vary without recompiling (the norm wrapper's params add the
    candidate groundings and the reward)."""

    masks: GroundingMasks  # the grounding the observation and the abstract actions read
    max_steps: jax.Array  # int32: time limit (truncation)
    transfer_range: jax.Array  # int32: Chebyshev radius around the register where transfer works
    near_radius: jax.Array  # int32: Chebyshev radius of ``near``


@chex.dataclass(frozen=True)
class StoreState:
    pos: jax.Array  # int32[2] (y, x)
    heading: jax.Array  # int32 in 0..7, index into DIRECTIONS
    item_cell: jax.Array  # int32[I, 2]: shelf cell of each item, (-1, -1) while held
    held: jax.Array  # int32: index of the held item, -1 for none
    door_open: jax.Array  # bool
    motion: jax.Array  # int32[2]: displacement of the last step
    executed: jax.Array  # bool[B]: behaviors executed so far in this episode
    last: jax.Array  # int32: behavior executed in the last step, -1 if it failed
    t: jax.Array  # int32: steps taken
