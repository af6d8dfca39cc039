"""The factory yard's layout and per-episode randomisation (belt schedule, start).

Legend: ``#`` wall, ``B`` conveyor belt (boxes ride on it from left to right), ``P`` pallet
stack (obstacle), ``H`` container hatch, ``G`` yard gate (in the border wall), ``.`` floor.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from normrl.envs.factory_yard.types import BOXES, SLOTS
from normrl.envs.store.generator import Layout, random_injection

ROWS = (
    "###################",
    "#.................#",
    "#BBBBBBBBBBBBBBB..#",
    "#.................#",
    "#.................#",
    "#..PP........PP...#",
    "#..PP........PP...#",
    "#.................#",
    "#........H........#",
    "#.................#",
    "#.................#",
    "#..PP........PP...#",
    "#.................#",
    "#.................#",
    "#########G#########",
)


def parse() -> tuple[Layout, np.ndarray]:
    """The layout (walls include belt and pallets) and the belt cells, upstream first."""
    layout = Layout.parse(ROWS, markers="HG")
    grid = np.array([list(r) for r in ROWS])
    belt = np.argwhere(grid == "B").astype(np.int32)
    return layout, belt[np.argsort(belt[:, 1])]


def sample_episode(key: jax.Array, layout: Layout, box_rate: jax.Array):
    """``(schedule int32[SLOTS], pos int32[2], heading int32)``: which box type (+1, 0 for
    none) each belt slot carries, with at least one of every type, and Forky's start."""
    k_has, k_type, k_force, k_pos, k_heading = jax.random.split(key, 5)
    has = jax.random.uniform(k_has, (SLOTS,)) < box_rate
    kind = jax.random.randint(k_type, (SLOTS,), 1, len(BOXES) + 1)
    schedule = jnp.where(has, kind, 0)
    # every type appears at least once, so every grounding of Goods is achievable
    forced = random_injection(k_force, len(BOXES), SLOTS)
    schedule = schedule.at[forced].set(jnp.arange(1, len(BOXES) + 1))
    pos = jnp.asarray(layout.free)[jax.random.randint(k_pos, (), 0, len(layout.free))]
    return schedule.astype(jnp.int32), pos, jax.random.randint(k_heading, (), 0, 8)
