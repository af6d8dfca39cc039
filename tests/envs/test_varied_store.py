"""StoreVaried-v0: each per-episode variation does what its card says, and with every rate
at 0 it is Store-v0 step for step."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from normrl.envs.registry import make
from normrl.envs.store.types import LEFT, TRANSFER, WAIT
from normrl.envs.varied_store.env import shelf_successors

KEY = jax.random.key(7)
OFF = dict(slow_rate=0.0, handover_rate=0.0, absent_rate=0.0, move_rate=0.0)


def _make(**rates):
    return make("StoreVaried-v0", view="standard", **{**OFF, **rates})


def _world(env):
    return env.env  # the norm wrapper's world


def _step(env, params, state, behavior):
    return env.jit_step(KEY, state, jnp.int32(behavior), params)[1]


def test_every_rate_at_zero_is_the_store():
    varied, vp = make("StoreVaried-v0", view="abstract", institution="store", **OFF)
    store, sp = make("Store-v0", view="abstract", institution="store")
    (ov, sv), (os_, ss) = varied.jit_reset(KEY, vp), store.jit_reset(KEY, sp)
    for action in np.random.default_rng(0).integers(0, store.num_actions, 60):
        ov, sv, rv, *_ = varied.jit_step(KEY, sv, jnp.int32(action), vp)
        os_, ss, rs, *_ = store.jit_step(KEY, ss, jnp.int32(action), sp)
        np.testing.assert_array_equal(ov, os_)
        assert float(rv) == float(rs)


def test_slow_moves_take_two_steps():
    env, params = _make(slow_rate=1.0)
    _, state = env.jit_reset(KEY, params)
    heading = int(state.heading)
    state = _step(env, params, state, LEFT)
    assert int(state.heading) == (heading - 1) % 8 and bool(state.busy)
    state = _step(env, params, state, LEFT)  # the second step of the turn: nothing happens
    assert int(state.heading) == (heading - 1) % 8 and not bool(state.busy)
    assert not np.asarray(state.motion).any()


def test_a_handover_payment_takes_the_item_and_needs_one():
    env, params = _make(handover_rate=1.0)
    _, state = env.jit_reset(KEY, params)
    register = np.asarray(_world(env)._fixed_cells[0])
    state = state.replace(pos=jnp.asarray(register + np.array([1, 0]), jnp.int32))
    assert not bool(_step(env, params, state, TRANSFER).executed[TRANSFER])  # nothing to pay with
    state = state.replace(held=jnp.int32(3))
    paid = _step(env, params, state, TRANSFER)
    assert bool(paid.executed[TRANSFER]) and int(paid.held) == -1


def test_absent_items_appear_later():
    env, params = _make(absent_rate=1.0)
    _, state = env.jit_reset(KEY, params)
    appear = np.asarray(state.appear)
    assert (appear >= 1).all() and (np.asarray(state.item_cell) == -1).all()
    first = int(appear.argmin())
    for _ in range(int(appear.min())):
        state = _step(env, params, state, WAIT)
    assert (np.asarray(state.item_cell[first]) >= 0).all()


def test_riding_items_move_along_their_row():
    env, params = _make(move_rate=1.0)
    world = _world(env)
    _, state = env.jit_reset(KEY, params)
    before = np.asarray(state.item_cell)
    for _ in range(4):  # move_every
        state = _step(env, params, state, WAIT)
    after = np.asarray(state.item_cell)
    successor = shelf_successors(world.layout.shelves)
    shelves = world.layout.shelves
    index = {tuple(c): i for i, c in enumerate(shelves.tolist())}
    np.testing.assert_array_equal(after, shelves[successor[[index[tuple(c)] for c in
                                                            before.tolist()]]])
    assert (after[:, 0] == before[:, 0]).all() and (after != before).any()


def test_shelf_successors_permute_each_row():
    shelves = np.array([[2, 2], [2, 3], [2, 4], [4, 2]])
    np.testing.assert_array_equal(shelf_successors(shelves), [1, 2, 0, 3])
