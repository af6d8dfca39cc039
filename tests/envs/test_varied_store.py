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


def test_a_moved_door_is_where_the_rays_see_it_and_the_only_one_that_opens():
    from normrl.envs.store.types import OPEN_DOOR
    from normrl.envs.varied_store.env import door_cells

    env, params = _make(door_rate=1.0)
    world = _world(env)
    top = world.layout.fixed["D"]
    doors = door_cells(world.layout.shape, top)
    seen = set()
    for i in range(12):
        _, state = env.jit_reset(jax.random.key(i), params)
        seen.add(tuple(np.asarray(state.door).tolist()))
    assert seen == {tuple(d) for d in doors[1:].tolist()}  # never the top wall
    _, state = env.jit_reset(KEY, params)
    door = np.asarray(state.door)
    inward = np.sign(np.asarray(world.layout.shape) // 2 - door) * (door != np.asarray(
        world.layout.shape) // 2)
    heading = [tuple(d) for d in np.asarray(world._dirs).tolist()].index(tuple(-inward))
    facing = state.replace(pos=jnp.asarray(door + inward, jnp.int32), heading=jnp.int32(heading))
    hit_code, hit_dist = world.ray_hits(facing)
    middle = len(hit_code) // 2  # the ray straight ahead
    assert int(hit_code[middle]) == 2 + world.door_obj and float(hit_dist[middle]) < 0.1
    opened = _step(env, params, facing, OPEN_DOOR)
    assert bool(opened.executed[OPEN_DOOR]) and bool(opened.door_open)
    # in front of the top wall's cell, where the door was, nothing opens and the rays see wall
    old = state.replace(pos=jnp.asarray(np.asarray(top) + [1, 0], jnp.int32), heading=jnp.int32(0))
    assert not bool(_step(env, params, old, OPEN_DOOR).executed[OPEN_DOOR])
    assert int(world.ray_hits(old)[0][middle]) == 1  # OBSTACLE


def test_a_barrier_walls_off_the_top_band_but_one_end():
    from normrl.envs.varied_store.env import band_gaps

    env, params = _make(barrier_rate=1.0)
    world = _world(env)
    gaps = band_gaps(world.layout)
    assert gaps[:, 1].tolist() == [1, 6, 7, 8, 13]  # the 13-item store's top band
    kept = set()
    for i in range(16):
        _, state = env.jit_reset(jax.random.key(i), params)
        walled = {tuple(c) for c in np.asarray(state.barrier).tolist()}
        (end,) = {tuple(c) for c in gaps.tolist()} - walled
        kept.add(end[1])
        assert tuple(np.asarray(state.pos).tolist()) not in walled
    assert kept == {1, 13}
    # standing below a walled gap facing it: the rays see wall, and forward does not move
    cell = np.asarray(state.barrier[0])
    below = state.replace(pos=jnp.asarray(cell + [1, 0], jnp.int32), heading=jnp.int32(0))
    middle = len(world.ray_hits(below)[0]) // 2
    assert int(world.ray_hits(below)[0][middle]) == 1 and float(world.ray_hits(below)[1][middle]) < 0.1
    from normrl.envs.store.types import FORWARD
    assert (np.asarray(_step(env, params, below, FORWARD).pos) == cell + [1, 0]).all()


def test_the_picture_draws_the_moved_door_and_the_barrier():
    from normrl.envs.store.viewer import scene

    env, params = _make(door_rate=1.0, barrier_rate=1.0)
    _, state = env.jit_reset(KEY, params)
    drawn = scene(_world(env), state)
    door = tuple(np.asarray(state.door).tolist())
    assert door in [cell for cell, *_ in drawn.boxes]
    assert all(drawn.rows[y][x] == "#" for y, x in np.asarray(state.barrier).tolist())


def test_a_restocked_item_is_back_on_its_shelf_and_can_be_picked_again():
    from normrl.envs.store.types import PICK

    env, params = _make(restock_rate=1.0, handover_rate=1.0)
    _, state = env.jit_reset(KEY, params)
    cell = np.asarray(state.item_cell[0])
    facing = state.replace(pos=jnp.asarray(cell - [1, 0], jnp.int32), heading=jnp.int32(4))
    picked = _step(env, params, facing, PICK)
    assert int(picked.held) == 0 and (np.asarray(picked.item_cell[0]) == -1).all()
    for _ in range(9):
        picked = _step(env, params, picked, WAIT)
    assert (np.asarray(picked.item_cell[0]) == -1).all()
    back = _step(env, params, picked, WAIT)  # restock_steps (10) after the pick
    assert (np.asarray(back.item_cell[0]) == cell).all()
    again = _step(env, params, back.replace(held=jnp.int32(-1)), PICK)  # hands empty again
    assert int(again.held) == 0 and (np.asarray(again.item_cell[0]) == -1).all()


def test_the_exit_store_moves_the_door_and_restocks_in_half_the_episodes():
    from normrl.envs.varied_store.env import RATES

    _, params = make("StoreVariedExit-v0")
    _, plain = make("StoreVaried-v0")
    changed = {"door_rate": 0.5, "restock_rate": 0.5}
    for name, default in RATES.items():
        assert float(getattr(params, name)) == changed.get(name, default)
        assert float(getattr(plain, name)) == default
    assert float(make("StoreVariedExit-v0", door_rate=0.0)[1].door_rate) == 0.0


def test_packed_shelves_put_the_items_side_by_side_in_random_order():
    env, params = _make(pack_rate=1.0)
    world = _world(env)
    cells = world._shelves.shape[0]
    orders = set()
    for i in range(6):
        _, state = env.jit_reset(jax.random.key(i), params)
        shelf = np.asarray(state.inner.shelf)
        start = shelf.min() if shelf.max() - shelf.min() < world.num_items else None
        if start is None:  # the run wraps round from the last shelf cell to the first
            start = int(np.setdiff1d(np.arange(cells), shelf).max()) + 1
        np.testing.assert_array_equal(np.sort((shelf - start) % cells),
                                      np.arange(world.num_items))
        np.testing.assert_array_equal(state.inner.item_cell, world._shelves[shelf])
        orders.add(tuple(np.argsort((shelf - start) % cells)))
    assert len(orders) > 1  # which item stands where is drawn
    unpacked, up = _make(pack_rate=0.0)
    _, state = unpacked.jit_reset(jax.random.key(0), up)
    shelf = np.sort(np.asarray(state.inner.shelf))
    assert np.any(np.diff(shelf) > 1)  # scattered, as in Store-v0
