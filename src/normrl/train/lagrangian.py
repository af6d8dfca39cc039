"""PPO-Lagrangian: expected episode cost kept under a limit by a Lagrange multiplier.

The cost of a step is the number of violations it commits (a norm entering v), per norm; the
cost of an episode is their sum, the number of violations in it. With limits ``d`` (one for the
total, or one per norm) and the mean cost ``J`` of the episodes that ended in an update, the
multiplier follows projected gradient ascent, ``λ ← max(0, λ + lr (J − d))``, and the policy
learns from the penalised advantage ``(A_r − Σ_k λ_k A_c,k) / (1 + Σ_k λ_k)`` (the scaling
keeps its size that of ``A_r``), where ``A_c`` are the GAE advantages of a cost critic.
Pure functions over :class:`Constraint`, in the style of optax.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from normrl.errors import NormrlError
from normrl.train.advantages import gae
from normrl.train.config import check_cost_limits


class Constraint(NamedTuple):
    multiplier: jax.Array  # float32[K]: one Lagrange multiplier per limit
    episode_cost: jax.Array  # float32[E, K]: the cost so far of each environment's episode


class CostBatch(NamedTuple):  # what :func:`normrl.train.advantages.gae` reads
    reward: jax.Array
    value: jax.Array
    done: jax.Array


def cost_weights(limits: Sequence[float], num_norms: int) -> tuple[np.ndarray, np.ndarray]:
    """``(W float32[K, N], d float32[K])``: the cost k of a step is ``W[k] @ violations``; one
    limit bounds the total (K = 1), N limits bound each norm (K = N)."""
    check_cost_limits(limits)
    if len(limits) == 1:
        return np.ones((1, num_norms), np.float32), np.asarray(limits, np.float32)
    if len(limits) == num_norms:
        return np.eye(num_norms, dtype=np.float32), np.asarray(limits, np.float32)
    raise NormrlError(f"--cost-limit gives {len(limits)} numbers and the institution has "
                      f"{num_norms} norms; give one (a limit on the total) or {num_norms} (one "
                      "per norm, in the institution's order)")


def init(num_envs: int, num_costs: int, multiplier: float = 0.0) -> Constraint:
    return Constraint(jnp.full(num_costs, multiplier, jnp.float32),
                      jnp.zeros((num_envs, num_costs), jnp.float32))


def update_multiplier(multiplier: jax.Array, mean_cost: jax.Array, limits: jax.Array,
                      lr: float, episodes: jax.Array) -> jax.Array:
    """``max(0, λ + lr (J − d))``, unchanged when no episode ended (no estimate of J)."""
    stepped = jnp.maximum(0.0, multiplier + lr * (mean_cost - limits))
    return jnp.where(episodes > 0, stepped, multiplier)


def penalised_advantage(reward_adv: jax.Array, cost_adv: jax.Array,
                        multiplier: jax.Array) -> jax.Array:
    """``(A_r − Σ_k λ_k A_c[..., k]) / (1 + Σ_k λ_k)``."""
    return (reward_adv - cost_adv @ multiplier) / (1.0 + multiplier.sum())


def cost_gae(costs: jax.Array, values: jax.Array, done: jax.Array, last_value: jax.Array,
             gamma: float, lam: float) -> tuple[jax.Array, jax.Array]:
    """GAE advantages and targets of each cost ([T, E, K] costs and values, [T, E] done)."""
    def one(cost, value, last):
        return gae(CostBatch(cost, value, done), last, gamma, lam)

    return jax.vmap(one, in_axes=(-1, -1, -1), out_axes=-1)(costs, values, last_value)


def cost_value_loss(values: jax.Array, targets: jax.Array) -> jax.Array:
    return 0.5 * jnp.mean((values - targets) ** 2)
