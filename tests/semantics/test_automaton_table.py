"""The memo table of the batched NumPy step gives what stepping every time gives, also when
it is emptied for want of room."""

from __future__ import annotations

import numpy as np
import pytest

from normrl.semantics.automaton import Table


def counting_step(states, frames):
    """A counter that adds the frame's value (states and frames stacked on axis 0)."""
    after = (states[0] + frames["x"]) % 97, states[1] | (frames["x"] == 3)
    return after, (after[0] * 2, after[1])


def table(limit: int) -> Table:
    initial = (np.int64(0), np.bool_(False))
    return Table(counting_step, initial, lambda key: {"x": np.int64(key)},
                 finish=lambda out: (out[0],), describe=lambda s: (s[0], s[1]), limit=limit)


@pytest.mark.parametrize("limit", [1 << 22, 64])
def test_table_steps_like_the_step_function(limit):
    rng = np.random.default_rng(0)
    memo, batch = table(limit), 8
    sids = np.full(batch, memo.initial, np.intp)
    plain = (np.zeros(batch, np.int64), np.zeros(batch, bool))
    for _ in range(300):
        keys = rng.integers(0, 7, size=batch).tolist()
        sids, (doubled,), (count, seen) = memo.step(sids, keys)
        plain, out = counting_step(plain, {"x": np.array(keys)})
        np.testing.assert_array_equal(count, plain[0])
        np.testing.assert_array_equal(seen, plain[1])
        np.testing.assert_array_equal(doubled, out[0])
        np.testing.assert_array_equal(memo.state_outputs(sids)[0], plain[0])
    states, frames, _ = memo.size
    if limit == 64:  # the table was emptied and refilled instead of growing
        assert states * frames <= 4 * limit
    else:
        assert frames == 7 and states > 97  # every state met is remembered
