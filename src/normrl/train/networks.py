"""Actor-critic MLPs as plain JAX pytrees (no framework: parameters are dicts of arrays,
which also makes checkpoints a flat list of named arrays)."""

from __future__ import annotations

from collections.abc import Sequence
from functools import cache
from typing import Literal

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

Precision = Literal["auto", "float32", "bfloat16"]


@cache
def native_bf16() -> bool:
    """Whether bf16 matmuls run natively here: a GPU or TPU, or an x86 CPU with AVX512-BF16 or
    AMX (elsewhere XLA emulates them, slower than f32)."""
    if jax.default_backend() in ("gpu", "tpu"):
        return True
    try:
        with open("/proc/cpuinfo") as cpuinfo:
            flags = next((line for line in cpuinfo if line.startswith("flags")), "").split()
    except OSError:
        return False
    return "avx512_bf16" in flags or "amx_bf16" in flags


def resolve_precision(precision: Precision) -> Literal["float32", "bfloat16"]:
    """``auto``: bfloat16 where it is native (:func:`native_bf16`), else float32."""
    if precision == "auto":
        return "bfloat16" if native_bf16() else "float32"
    return precision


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


def _materialised_transpose(a: jax.Array) -> jax.Array:
    # XLA folds a plain transpose into the dot as a transposed operand, and its CPU backend
    # then upcasts a bf16 dot to f32 (half the speed); a physical copy keeps the dot in bf16.
    rows, cols = a.shape
    swapped = jnp.swapaxes(a.reshape(rows, cols, 1), 0, 1).reshape(cols, rows)
    return lax.optimization_barrier(swapped)


@jax.custom_vjp
def bf16_matmul(x: jax.Array, w: jax.Array) -> jax.Array:
    """``x @ w`` with bf16 operands and f32 accumulation, forward and backward (the weights
    and everything outside the matmuls stay f32)."""
    return jnp.dot(x.astype(jnp.bfloat16), w.astype(jnp.bfloat16),
                   preferred_element_type=jnp.float32)


def _bf16_matmul_fwd(x, w):
    xb, wb = x.astype(jnp.bfloat16), w.astype(jnp.bfloat16)
    return jnp.dot(xb, wb, preferred_element_type=jnp.float32), (xb, wb)


def _bf16_matmul_bwd(residuals, grad):
    xb, wb = residuals
    gb = grad.astype(jnp.bfloat16)
    grad_x = lax.dot_general(gb, wb, (((1,), (1,)), ((), ())), preferred_element_type=jnp.float32)
    grad_w = jnp.dot(_materialised_transpose(xb), gb, preferred_element_type=jnp.float32)
    return grad_x, grad_w


bf16_matmul.defvjp(_bf16_matmul_fwd, _bf16_matmul_bwd)


def _matmul(x: jax.Array, w: jax.Array, precision: Precision) -> jax.Array:
    if resolve_precision(precision) == "float32":
        return x @ w
    # the custom rule is written for one [batch, in] matrix; other ranks go through a reshape
    lead = x.shape[:-1]
    return bf16_matmul(x.reshape(-1, x.shape[-1]), w).reshape(lead + (w.shape[-1],))


def apply_mlp(layers: list[dict], x: jax.Array, precision: Precision = "float32") -> jax.Array:
    for layer in layers[:-1]:
        x = jnp.tanh(_matmul(x, layer["w"], precision) + layer["b"])
    return _matmul(x, layers[-1]["w"], precision) + layers[-1]["b"]


def init_actor_critic(key: jax.Array, obs_size: int, num_actions: int,
                      hidden: Sequence[int]) -> dict:
    actor_key, critic_key = jax.random.split(key)
    return {"actor": init_mlp(actor_key, [obs_size, *hidden, num_actions], 0.01),
            "critic": init_mlp(critic_key, [obs_size, *hidden, 1], 1.0)}


def actor_critic(params: dict, obs: jax.Array,
                 precision: Precision = "float32") -> tuple[jax.Array, jax.Array]:
    """``(logits [..., num_actions], value [...])``; ``precision`` is that of the matmuls."""
    return (apply_mlp(params["actor"], obs, precision),
            apply_mlp(params["critic"], obs, precision)[..., 0])


def flops_per_forward(obs_size: int, num_actions: int, hidden: Sequence[int]) -> int:
    """Multiply-adds x 2 of one actor and one critic forward pass for one observation."""
    total = 0
    for out in (num_actions, 1):
        sizes = [obs_size, *hidden, out]
        total += sum(2 * a * b for a, b in zip(sizes[:-1], sizes[1:]))
    return total


# ---- recurrent actor-critic ------------------------------------------------------------------
# A shared torso (the hidden layers, tanh), one GRU cell, and linear actor and critic heads.
# The policy's memory is the GRU state; a feed-forward network has a memory of width 0, so
# callers carry it the same way for both (:func:`initial_memory`, :func:`policy_step`).

def init_recurrent_actor_critic(key: jax.Array, obs_size: int, num_actions: int,
                                hidden: Sequence[int], units: int) -> dict:
    torso_key, gru_key, actor_key, critic_key = jax.random.split(key, 4)
    sizes = [obs_size, *hidden]
    x_key, h_key = jax.random.split(gru_key)
    return {"torso": init_mlp(torso_key, sizes, float(np.sqrt(2.0))),
            "gru": {"wx": _scaled_normal(x_key, (sizes[-1], 3 * units), 1.0),
                    "wh": _scaled_normal(h_key, (units, 3 * units), 1.0),
                    "bx": jnp.zeros((3 * units,), jnp.float32),
                    "bh": jnp.zeros((3 * units,), jnp.float32)},
            "actor": init_mlp(actor_key, [units, num_actions], 0.01),
            "critic": init_mlp(critic_key, [units, 1], 1.0)}


def is_recurrent(params: dict) -> bool:
    return "gru" in params


def memory_size(params: dict) -> int:
    """Width of the policy's memory: the GRU units, or 0 for a feed-forward network."""
    return int(params["gru"]["wh"].shape[-2]) if is_recurrent(params) else 0


def initial_memory(params: dict, batch: int) -> jax.Array:
    """The memory an episode starts with: zeros ``[batch, memory_size]``."""
    return jnp.zeros((batch, memory_size(params)), jnp.float32)


def _gru_cell(gru: dict, x_gates: jax.Array, h: jax.Array, precision: Precision) -> jax.Array:
    # x_gates: the input's share of the three gates (x @ wx + bx), computed outside the scan
    h_gates = _matmul(h, gru["wh"], precision) + gru["bh"]
    xr, xz, xn = jnp.split(x_gates, 3, axis=-1)
    hr, hz, hn = jnp.split(h_gates, 3, axis=-1)
    reset, update = jax.nn.sigmoid(xr + hr), jax.nn.sigmoid(xz + hz)
    candidate = jnp.tanh(xn + reset * hn)
    return (1.0 - update) * candidate + update * h


def _input_gates(params: dict, obs: jax.Array, precision: Precision) -> jax.Array:
    x = jnp.tanh(apply_mlp(params["torso"], obs, precision))
    return _matmul(x, params["gru"]["wx"], precision) + params["gru"]["bx"]


def _heads(params: dict, h: jax.Array, precision: Precision):
    return (apply_mlp(params["actor"], h, precision),
            apply_mlp(params["critic"], h, precision)[..., 0])


def policy_step(params: dict, obs: jax.Array, memory: jax.Array,
                precision: Precision = "float32"):
    """``(logits [B, A], value [B], memory [B, M])`` for one step of a batch of episodes,
    recurrent or feed-forward (whose memory passes through unchanged)."""
    if not is_recurrent(params):
        return (*actor_critic(params, obs, precision), memory)
    h = _gru_cell(params["gru"], _input_gates(params, obs, precision), memory, precision)
    return (*_heads(params, h, precision), h)


def recurrent_sequence(params: dict, obs: jax.Array, first: jax.Array, memory: jax.Array,
                       precision: Precision = "float32"):
    """Replay ``obs [T, B, ...]`` from ``memory [B, M]``, zeroing the memory where ``first``
    ``[T, B]`` marks an episode's first step: ``(logits [T, B, A], value [T, B])``."""
    x_gates = _input_gates(params, obs, precision)  # every step at once; only h is sequential

    def step(h, inputs):
        gates, starts = inputs
        h = _gru_cell(params["gru"], gates, jnp.where(starts[:, None], 0.0, h), precision)
        return h, h

    _, hs = lax.scan(step, memory, (x_gates, first))
    return _heads(params, hs, precision)
