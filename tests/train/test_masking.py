"""Invalid-action masking: masked actions are never sampled and get no gradient, and a row
that masks every action is read as allowing all, so the PPO loss is never NaN."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from normrl.train import masking
from normrl.train.config import TrainConfig
from normrl.train.ppo import Transition, ppo_loss

MASK = jnp.asarray([[True, False, True, False], [False, False, False, False],
                    [True, True, True, True]])


def test_masked_actions_are_never_sampled():
    logits = masking.masked_logits(jnp.zeros((3, 4)), MASK)
    draws = jax.random.categorical(jax.random.key(0), logits, shape=(2000, 3))
    assert set(np.unique(draws[:, 0])) == {0, 2}
    assert set(np.unique(draws[:, 1])) == {0, 1, 2, 3}  # nothing allowed: everything is
    assert np.isneginf(np.asarray(logits[0, [1, 3]])).all()


def test_no_mask_leaves_the_policy_unchanged():
    logits = jax.random.normal(jax.random.key(1), (5, 4))
    np.testing.assert_array_equal(masking.log_policy(logits, ()), jax.nn.log_softmax(logits))
    log_probs = jax.nn.log_softmax(logits)
    np.testing.assert_allclose(masking.entropy(log_probs),
                               -(jnp.exp(log_probs) * log_probs).sum(-1), rtol=1e-6)


def test_entropy_of_a_masked_row_is_that_of_the_allowed_actions():
    log_probs = masking.log_policy(jnp.zeros((3, 4)), MASK)
    np.testing.assert_allclose(masking.entropy(log_probs), [np.log(2), np.log(4), np.log(4)],
                               rtol=1e-6)


def test_the_ppo_loss_and_its_gradient_are_finite_with_an_all_masked_row():
    config = TrainConfig(preset="none")
    logits = jax.random.normal(jax.random.key(2), (3, 4))
    actions = jnp.asarray([2, 1, 3])  # row 1 masks every action; its action is kept
    old = jnp.take_along_axis(masking.log_policy(logits, MASK), actions[:, None], 1)[:, 0]
    tr = Transition(obs=None, action=actions, log_prob=old, value=jnp.zeros(3),
                    reward=jnp.zeros(3), done=jnp.zeros(3, bool), mask=MASK)

    def loss(logits):
        return ppo_loss(config, 0.01, logits, jnp.zeros(3), tr, jnp.asarray([1.0, -1.0, 0.5]),
                        jnp.zeros(3))[0]

    value, grad = jax.value_and_grad(loss)(logits)
    assert np.isfinite(float(value)) and np.isfinite(np.asarray(grad)).all()
    np.testing.assert_array_equal(np.asarray(grad[0, [1, 3]]), 0.0)  # masked: no gradient
    assert np.abs(np.asarray(grad[1])).sum() > 0  # the all-masked row learns as unmasked
