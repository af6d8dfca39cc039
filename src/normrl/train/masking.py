"""Invalid-action masking for a categorical policy: masked actions get logit −∞, in sampling
and in the loss, so they have probability 0 and no gradient.

A mask is bool[..., A] (True: allowed), or ``()`` for none (the policy is unchanged). A row
that allows no action is read as allowing every action, so the policy never has nothing to
choose from and no NaN reaches the loss: the shield reports such a step as a fallback.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp


def allowed(mask: jax.Array) -> jax.Array:
    """``mask`` with every empty row (no action allowed) made full."""
    return mask | ~jnp.any(mask, axis=-1, keepdims=True)


def masked_logits(logits: jax.Array, mask: Any) -> jax.Array:
    """Logits with the masked actions at −∞ (``mask`` ``()``: unchanged)."""
    if isinstance(mask, tuple) and not mask:
        return logits
    return jnp.where(allowed(mask), logits, -jnp.inf)


def log_policy(logits: jax.Array, mask: Any) -> jax.Array:
    """Log-probabilities of the masked policy (−∞ for masked actions)."""
    return jax.nn.log_softmax(masked_logits(logits, mask))


def entropy(log_probs: jax.Array) -> jax.Array:
    """The entropy of each row of log-probabilities; masked actions (−∞) add 0, with a
    finite gradient (the where is taken before the product, not after it)."""
    finite = jnp.isfinite(log_probs)
    safe = jnp.where(finite, log_probs, 0.0)
    return -jnp.sum(jnp.where(finite, jnp.exp(log_probs) * safe, 0.0), axis=-1)
