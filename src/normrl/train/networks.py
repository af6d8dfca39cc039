"""Actor-critic MLPs as plain JAX pytrees (no framework: parameters are dicts of arrays,
which also makes checkpoints a flat list of named arrays)."""

from __future__ import annotations

from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np


def _scaled_normal(key, shape, scale):
    # Not orthogonal init: its QR factorisation is a LAPACK kernel that waits on XLA's
    # intra-op thread pool from inside that pool, which deadlocks when the pool has two
    # threads (a 2-core machine) and the other one is blocked too. See docs/training.md.
    return jax.nn.initializers.variance_scaling(scale**2, "fan_in", "truncated_normal")(
        key, shape, jnp.float32)


def init_mlp(key: jax.Array, sizes: Sequence[int], last_scale: float) -> list[dict]:
    """Layers ``sizes[0] -> ... -> sizes[-1]``; weights with std scale/sqrt(fan_in) (scale sqrt 2
    for hidden layers, ``last_scale`` for the output), zero biases."""
    keys = jax.random.split(key, len(sizes) - 1)
    layers = []
    for i, (k, fan_in, fan_out) in enumerate(zip(keys, sizes[:-1], sizes[1:])):
        scale = last_scale if i == len(sizes) - 2 else float(np.sqrt(2.0))
        layers.append({"w": _scaled_normal(k, (fan_in, fan_out), scale),
                       "b": jnp.zeros((fan_out,), jnp.float32)})
    return layers


def apply_mlp(layers: list[dict], x: jax.Array) -> jax.Array:
    for layer in layers[:-1]:
        x = jnp.tanh(x @ layer["w"] + layer["b"])
    return x @ layers[-1]["w"] + layers[-1]["b"]


def init_actor_critic(key: jax.Array, obs_size: int, num_actions: int,
                      hidden: Sequence[int]) -> dict:
    actor_key, critic_key = jax.random.split(key)
    return {"actor": init_mlp(actor_key, [obs_size, *hidden, num_actions], 0.01),
            "critic": init_mlp(critic_key, [obs_size, *hidden, 1], 1.0)}


def actor_critic(params: dict, obs: jax.Array) -> tuple[jax.Array, jax.Array]:
    """``(logits [..., num_actions], value [...])``."""
    return apply_mlp(params["actor"], obs), apply_mlp(params["critic"], obs)[..., 0]


def flops_per_forward(obs_size: int, num_actions: int, hidden: Sequence[int]) -> int:
    """Multiply-adds x 2 of one actor and one critic forward pass for one observation."""
    total = 0
    for out in (num_actions, 1):
        sizes = [obs_size, *hidden, out]
        total += sum(2 * a * b for a, b in zip(sizes[:-1], sizes[1:]))
    return total
