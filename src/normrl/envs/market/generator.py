"""Per-episode randomisation of the market: the store's layouts and item placement, plus two
distinct start cells (Robby, Kobby) and a heading each."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from normrl.envs.store.generator import (
    LAYOUTS,
    Layout,
    random_injection,
    sample_placement,
)

__all__ = ["LAYOUTS", "Layout", "sample_market"]


def sample_market(key: jax.Array, layout: Layout, num_items: int, num_agents: int = 2):
    """``(item_cell int32[I, 2], pos int32[A, 2], heading int32[A])`` for a new episode."""
    k_store, k_pos, k_heading = jax.random.split(key, 3)
    item_cell, _, _ = sample_placement(k_store, layout, num_items)
    # distinct cells: two robots never start on top of each other
    starts = random_injection(k_pos, num_agents, len(layout.free))
    pos = jnp.asarray(layout.free)[starts]
    heading = jax.random.randint(k_heading, (num_agents,), 0, 8)
    return item_cell, pos, heading
