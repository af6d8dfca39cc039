"""Pieces every lattice world shares: the ray sensor and distance relations."""

from __future__ import annotations

import jax
import jax.numpy as jnp

FREE = 0  # cell code of floor; 1 is an obstacle, 2 + o object o


def cast_rays(rays: tuple[jax.Array, jax.Array, jax.Array], ray_length: float,
              codes: jax.Array, pos: jax.Array, heading: jax.Array):
    """``(hit_code int32[R], hit_dist float32[R])``: the first non-floor cell along each ray
    (code 0 and distance 1 when it sees nothing within ``ray_length``).

    ``rays`` = (offsets, dist, valid) from :func:`normrl.envs.store.generator.ray_table`.
    """
    offsets, dist, valid = (a[heading] for a in rays)
    cells = pos + offsets
    h, w = codes.shape
    inside = valid & (cells[..., 0] >= 0) & (cells[..., 0] < h) & (cells[..., 1] >= 0) \
        & (cells[..., 1] < w)
    seen = codes[jnp.clip(cells[..., 0], 0, h - 1), jnp.clip(cells[..., 1], 0, w - 1)]
    hit = inside & (seen != FREE)
    first = jnp.argmax(hit, axis=1)
    any_hit = jnp.any(hit, axis=1)
    rows = jnp.arange(offsets.shape[0])
    hit_code = jnp.where(any_hit, seen[rows, first].astype(jnp.int32), 0)
    hit_dist = jnp.where(any_hit, jnp.minimum(dist[rows, first] / ray_length, 1.0), 1.0)
    return hit_code, hit_dist


def chebyshev(cells: jax.Array, pos: jax.Array) -> jax.Array:
    """int32[...]: king-move distance from ``pos`` to each cell (the lattice's metric)."""
    return jnp.max(jnp.abs(cells - pos), axis=-1)
