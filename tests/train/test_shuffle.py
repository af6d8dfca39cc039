"""The sort-free minibatch order: a bijection, and statistically a shuffle."""

import jax
import numpy as np
import pytest

from normrl.train.shuffle import shuffled_indices


@pytest.mark.parametrize("n", [1, 2, 3, 5, 64, 1000, 8192, 8193])
def test_every_index_once(n):
    order = np.asarray(shuffled_indices(jax.random.PRNGKey(n), n))
    assert order.dtype == np.int32 and order.shape == (n,)
    assert sorted(order.tolist()) == list(range(n))


def test_the_key_decides_the_order():
    a, b = (np.asarray(shuffled_indices(jax.random.PRNGKey(s), 4096)) for s in (0, 1))
    again = np.asarray(shuffled_indices(jax.random.PRNGKey(0), 4096))
    assert (a == again).all()
    assert (a != b).mean() > 0.99
    assert (a != np.arange(4096)).mean() > 0.99


def test_minibatches_look_random():
    """Over many keys, each index falls into each of M minibatches equally often, and samples
    that sit together in the batch (neighbours, or one env's consecutive steps at a stride of
    num_envs) share a minibatch at the rate a uniform shuffle gives: (m - 1) / (n - 1)."""
    n, minibatches, trials = 1024, 8, 400
    size = n // minibatches
    orders = jax.jit(jax.vmap(lambda k: shuffled_indices(k, n)))(
        jax.random.split(jax.random.PRNGKey(7), trials))
    batch_of = np.empty((trials, n), np.int64)  # the minibatch each index lands in
    batch_of[np.arange(trials)[:, None], np.asarray(orders)] = np.arange(n) // size
    counts = np.stack([(batch_of == m).sum(0) for m in range(minibatches)], 1)  # [n, M]
    expected = trials / minibatches
    chi2 = ((counts - expected) ** 2 / expected).sum()
    dof = n * (minibatches - 1)
    assert abs(chi2 - dof) / np.sqrt(2 * dof) < 5
    uniform = (size - 1) / (n - 1)
    for stride in (1, 2, 3, 32, 64, 128, 512):
        shared = (batch_of[:, stride:] == batch_of[:, :-stride]).mean()
        assert abs(shared - uniform) < 0.006, (stride, shared)
