"""Store layouts and the per-episode randomisation (item placement, start cell and heading).

The walls, shelves, register and door of a size are fixed; an episode draws which shelf cell
holds each item (a random injection of items into shelf cells) and Robby's free start cell
and heading from its key.

Legend: ``#`` wall, ``S`` shelf cell (an item may stand on it), ``R`` register, ``D`` door
(in the border wall), ``.`` floor.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

LAYOUTS = {
    3: (
        "#####D#####",
        "#.........#",
        "#.SSS.SSS.#",
        "#.........#",
        "#.........#",
        "#....R....#",
        "#.........#",
        "#.........#",
        "#.SSS.SSS.#",
        "#.........#",
        "###########",
    ),
    13: (
        "#######D#######",
        "#.............#",
        "#.SSSS...SSSS.#",
        "#.............#",
        "#.SSSS...SSSS.#",
        "#.............#",
        "#......R......#",
        "#.............#",
        "#.SSSS...SSSS.#",
        "#.............#",
        "#.SSSS...SSSS.#",
        "#.............#",
        "###############",
    ),
}

FREE, OBSTACLE = 0, 1  # cell codes; an object o occupies code 2 + o


@dataclass(frozen=True)
class Layout:
    """A parsed layout: numpy constants the jitted step closes over."""

    rows: tuple[str, ...]
    walls: np.ndarray  # bool[H, W]: wall or shelf (everything a robot cannot enter but floor)
    shelves: np.ndarray  # int32[S, 2]: shelf cells (y, x)
    free: np.ndarray  # int32[F, 2]: floor cells, the possible start cells
    fixed: dict[str, tuple[int, int]]  # marker letter -> cell (register R, door D, ...)

    @property
    def shape(self) -> tuple[int, int]:
        return self.walls.shape

    @classmethod
    def parse(cls, rows: tuple[str, ...], markers: str = "RD") -> Layout:
        if len({len(r) for r in rows}) != 1:
            raise ValueError("layout rows differ in length")
        grid = np.array([list(r) for r in rows])
        fixed = {m: tuple(int(v) for v in np.argwhere(grid == m)[0]) for m in markers
                 if (grid == m).any()}
        return cls(rows, grid != ".", np.argwhere(grid == "S").astype(np.int32),
                   np.argwhere(grid == ".").astype(np.int32), fixed)

    def base_codes(self, fixed_objects: dict[str, int]) -> np.ndarray:
        """int8[H, W]: FREE, OBSTACLE, or 2 + object index for the fixed objects."""
        codes = np.where(self.walls, OBSTACLE, FREE).astype(np.int8)
        for marker, obj in fixed_objects.items():
            codes[self.fixed[marker]] = 2 + obj
        return codes


def sample_placement(key: jax.Array, layout: Layout, num_items: int):
    """``(item_cell int32[I, 2], pos int32[2], heading int32)`` for a new episode."""
    if num_items > len(layout.shelves):
        raise ValueError(f"{num_items} items but only {len(layout.shelves)} shelf cells")
    k_items, k_pos, k_heading = jax.random.split(key, 3)
    order = random_injection(k_items, num_items, len(layout.shelves))
    item_cell = jnp.asarray(layout.shelves)[order]
    pos = jnp.asarray(layout.free)[jax.random.randint(k_pos, (), 0, len(layout.free))]
    heading = jax.random.randint(k_heading, (), 0, 8)
    return item_cell, pos, heading


def random_injection(key: jax.Array, k: int, n: int) -> jax.Array:
    """int32[k]: k distinct indices of range(n), uniformly at random.

    Ranks of n random words by pairwise comparison (O(n²) but branch-free): XLA's sort, which
    ``jax.random.permutation`` uses, made resets ten times slower than steps on CPU.
    """
    u = jax.random.bits(key, (n,), jnp.uint32)
    index = jnp.arange(n)
    below = (u[None, :] < u[:, None]) | ((u[None, :] == u[:, None]) & (index[None, :] < index[:, None]))
    rank = jnp.sum(below, axis=1)
    return jnp.argmax(rank[None, :] == jnp.arange(k)[:, None], axis=1).astype(jnp.int32)
