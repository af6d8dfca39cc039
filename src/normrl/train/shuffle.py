"""Minibatch order without a sort.

``jax.random.permutation`` shuffles by two key-value sorts, and XLA's CPU sort calls a
comparator per comparison: for the fast preset's 8,192 samples it took 3.0 ms per epoch, a
quarter of a whole PPO update (docs/benchmarks.md). :func:`shuffled_indices` builds a
pseudorandom permutation from a keyed Feistel network instead: a bijection of range(2^k), the
smallest such range (k even) that holds ``n``, computed element by element, whose images
below ``n`` are then compacted in order (cycle-walking done as one prefix sum). It is O(2^k)
elementwise work and one scatter: about 0.4 ms for 8,192 indices, against 3.4 ms.

The permutation is not drawn uniformly from all n! (no key of a few words could), but each
round mixes with a full-avalanche integer hash, so which samples share a minibatch looks
random to PPO, which is all it needs (tests/train/test_shuffle.py checks the statistics).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

ROUNDS = 6


def _mix(x: jax.Array) -> jax.Array:
    # "lowbias32" (C. Wellons): every input bit flips about half the output bits
    x = x ^ (x >> 16)
    x = x * jnp.uint32(0x7FEB352D)
    x = x ^ (x >> 15)
    x = x * jnp.uint32(0x846CA68B)
    return x ^ (x >> 16)


def shuffled_indices(key: jax.Array, n: int) -> jax.Array:
    """int32[n]: every index of ``range(n)`` once, in an order drawn from ``key``."""
    bits = max(2, (n - 1).bit_length())
    bits += bits % 2  # two equal halves
    half = bits // 2
    mask = jnp.uint32((1 << half) - 1)
    round_keys = jax.random.bits(key, (ROUNDS,), jnp.uint32)
    index = jnp.arange(1 << bits, dtype=jnp.uint32)
    left, right = index >> half, index & mask
    for r in range(ROUNDS):
        left, right = right, (left ^ _mix(right ^ round_keys[r])) & mask
    image = (left << half) | right
    inside = image < n
    slot = jnp.where(inside, jnp.cumsum(inside) - 1, n)
    return jnp.zeros(n, jnp.int32).at[slot].set(image.astype(jnp.int32), mode="drop")
