"""The factory yard's state and parameters (JAX pytrees) and its fixed vocabulary."""

from __future__ import annotations

import chex
import jax

from normrl.grounding import GroundingMasks

AGENT = "forky"
BEHAVIORS = ("forward", "backward", "left", "right", "wait", "lift", "leave", "open_gate")
FORWARD, BACKWARD, LEFT, RIGHT, WAIT, LIFT, LEAVE, OPEN_GATE = range(len(BEHAVIORS))
MOVEMENT = (FORWARD, BACKWARD, LEFT, RIGHT, WAIT)  # same primitives as the store's
BOXES = ("box1", "box2", "box3")
FIXED_OBJECTS = ("hatch", "gate")
SLOTS = 24  # belt schedule length: the belt shows 15 of them, the rest are in transit


@chex.dataclass(frozen=True)
class FactoryParams:
    masks: GroundingMasks  # the grounding the observation and the abstract actions read
    max_steps: jax.Array  # int32
    transfer_range: jax.Array  # int32: Chebyshev radius around the hatch where leave works
    near_radius: jax.Array  # int32
    belt_every: jax.Array  # int32: the belt moves one cell every this many steps
    box_rate: jax.Array  # float32: chance that a schedule slot carries a box


@chex.dataclass(frozen=True)
class FactoryState:
    pos: jax.Array  # int32[2]
    heading: jax.Array  # int32
    held: jax.Array  # int32: box type held, -1 for none
    busy: jax.Array  # bool: Forky is finishing a move (a move takes two steps)
    schedule: jax.Array  # int32[SLOTS]: box type + 1 per slot, 0 for an empty slot
    lifted: jax.Array  # bool[SLOTS]: the slot's box has been lifted off the belt
    shift: jax.Array  # int32: cells the belt has moved, t // belt_every
    gate_open: jax.Array  # bool
    motion: jax.Array  # int32[2]
    executed: jax.Array  # bool[B]
    last: jax.Array  # int32
    t: jax.Array  # int32
