"""Generalised advantage estimation, shared by PPO, its recurrent and multi-agent forms and
the Lagrangian cost critics."""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp


def gae(batch: Any, last_value: jax.Array, gamma: float, lam: float):
    """Generalised advantage estimates and value targets, by a reverse scan over time."""
    def backward(carry, transition):
        advantage, next_value = carry
        not_done = 1.0 - transition.done.astype(jnp.float32)
        delta = transition.reward + gamma * next_value * not_done - transition.value
        advantage = delta + gamma * lam * not_done * advantage
        return (advantage, transition.value), advantage

    _, advantages = jax.lax.scan(backward, (jnp.zeros_like(last_value), last_value), batch,
                                 reverse=True)
    return advantages, advantages + batch.value
