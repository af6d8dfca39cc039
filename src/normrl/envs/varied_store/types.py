"""The varied store's state and parameters: the store's, plus what an episode varies."""

from __future__ import annotations

import chex
import jax

from normrl.envs.store.types import StoreParams, StoreState


@chex.dataclass(frozen=True)
class VariedParams(StoreParams):
    slow_rate: jax.Array  # float32: chance that an episode's moves and turns take two steps
    handover_rate: jax.Array  # float32: chance that paying hands the held item over
    absent_rate: jax.Array  # float32: chance, per item, that it is absent at the start
    absent_steps: jax.Array  # int32: an absent item appears after 1 to this many steps
    move_rate: jax.Array  # float32: chance that the items ride along their shelf rows
    move_every: jax.Array  # int32: a riding item moves one shelf cell every this many steps
    door_rate: jax.Array  # float32: chance that the door is in another wall than the top one
    barrier_rate: jax.Array  # float32: chance that the top shelf band is open at one end only
    restock_rate: jax.Array  # float32: chance that a picked item is put back on its shelf
    restock_steps: jax.Array  # int32: a picked item is back this many steps after the pick
    pack_rate: jax.Array  # float32: chance that the items stand side by side on the shelves


@chex.dataclass(frozen=True)
class VariedState(StoreState):
    slow: jax.Array  # bool: this episode's moves take two steps
    busy: jax.Array  # bool: finishing a move; the action of this step does nothing
    handover: jax.Array  # bool: this episode's payment takes the held item
    moving: jax.Array  # bool: this episode's items ride along their shelf rows
    shelf: jax.Array  # int32[I]: the shelf cell (index) each item is on, or would be on
    appear: jax.Array  # int32[I]: the step from which each item is on its shelf
    gone: jax.Array  # bool[I]: picked (and not restocked)
    restock: jax.Array  # bool: this episode's picked items come back to their shelves
    door: jax.Array  # int32[2]: this episode's door cell
    barrier: jax.Array  # int32[G, 2]: the floor cells walled off this episode (-1 rows: none)
