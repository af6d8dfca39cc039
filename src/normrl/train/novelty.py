"""An intrinsic novelty bonus for exploration (count-based, with SimHash: Tang et al. 2017,
"#Exploration"): each observation is hashed to ``BITS`` bits, the signs of a fixed random
projection, and a step is paid ``scale / sqrt(n)`` where ``n`` counts the steps of the trial
whose observation fell in the same bucket, this one included. Pure functions, so the counts
live in the trainer's runner (and its checkpoints):

    counts = novelty.init()
    bonus, counts = novelty.update(counts, novelty.projection(obs_size), obs, scale)
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

BITS = 16
"""Bits of the hash: 65,536 buckets, far more than the abstract store's observations fill."""


def projection(observation_size: int, bits: int = BITS) -> jax.Array:
    """The fixed random projection ``float32[D, bits]`` (the same for every trial and run)."""
    return jax.random.normal(jax.random.PRNGKey(0), (observation_size, bits))


def init(bits: int = BITS) -> jax.Array:
    """No observation seen yet: ``int32[2 ** bits]`` zeros."""
    return jnp.zeros(2 ** bits, jnp.int32)


def buckets(matrix: jax.Array, obs: jax.Array) -> jax.Array:
    """``int32[E]``: each observation's bucket (its hash bits read as a binary number)."""
    bits = (obs.reshape(obs.shape[0], -1) @ matrix) > 0
    return jnp.sum(bits.astype(jnp.int32) << jnp.arange(matrix.shape[1], dtype=jnp.int32), -1)


def update(counts: jax.Array, matrix: jax.Array, obs: jax.Array, scale):
    """``(bonus float32[E], counts)``: the observations ``obs[E, ...]`` counted, then each
    step's bonus ``scale / sqrt(n)`` from its bucket's count."""
    bucket = buckets(matrix, obs)
    counts = counts.at[bucket].add(1)
    return scale / jnp.sqrt(counts[bucket].astype(jnp.float32)), counts
