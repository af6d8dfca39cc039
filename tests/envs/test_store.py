"""The store world: sizes, preconditions, frames, world invariants, groundings as data."""

from __future__ import annotations

from functools import cache

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import normrl
from normrl.envs.registry import make
from normrl.envs.store.env import store_domain
from normrl.envs.store.generator import FREE
from normrl.envs.store.types import BACKWARD, FORWARD, LEFT, PICK, TRANSFER, WAIT

STEPS = 40
KEY = jax.random.key(0)


@cache
def setup(name="Store-v0", **kw):
    env, params = make(name, **kw)
    return env, params, env.jit_reset, env.jit_step


@cache
def rollout_fn(name="Store-v0"):
    env, params, _, _ = setup(name)

    @jax.jit
    def rollout(key, actions):
        _, state = env.reset(key, params)

        def body(state, action):
            _, nxt, _, _, _, info = env.step(key, state, action, params)
            codes = env.codes(nxt.item_cell)
            return nxt, (nxt, info, codes, env.cast_rays(codes, nxt.pos, nxt.heading)[0])

        return jax.lax.scan(body, state, actions)[1]

    return rollout


def test_domains_match_yaml_files():
    for n in (3, 13):
        assert normrl.load_domain(f"institutions/store-{n}.domain.yaml") == store_domain(n)


@pytest.mark.parametrize("name,view,institution,size", [
    ("Store3-v0", "standard", "store-basic", 78), ("Store-v0", "standard", "store-basic", 168),
    ("Store3-v0", "abstract", "store-basic", 54), ("Store-v0", "abstract", "store-basic", 54),
    ("Store3-v0", "abstract", "store", 64), ("Store-v0", "abstract", "store", 64)])
def test_observation_sizes(name, view, institution, size):
    env, params, _, _ = setup(name, view=view, institution=institution)
    obs, _ = jax.eval_shape(env.reset, jax.random.key(0), params)
    assert obs.shape == (size,) == (env.observation_size,)
    assert env.num_actions == (8 if view == "standard" else 5 + len(env.institution.acts))


def _ray_reference(codes: np.ndarray, env, pos, heading):
    """A plain walk along each ray's cells: the first non-floor code, 0 if none."""
    offsets, _, valid = (np.asarray(a)[heading] for a in env._rays)
    out = []
    for r in range(offsets.shape[0]):
        code = 0
        for cell, ok in zip(offsets[r], valid[r]):
            y, x = pos + cell
            if not ok or not (0 <= y < codes.shape[0] and 0 <= x < codes.shape[1]):
                break
            if codes[y, x] != FREE:
                code = int(codes[y, x])
                break
        out.append(code)
    return np.asarray(out)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**31 - 1),
       actions=st.lists(st.integers(0, 7), min_size=STEPS, max_size=STEPS))
def test_world_invariants(seed, actions):
    env, _params, _, _ = setup()
    states, info, codes, hits = jax.device_get(
        rollout_fn()(jax.random.key(seed), jnp.asarray(actions, jnp.int32)))
    base = np.asarray(env._base)
    shelves = {tuple(c) for c in env.layout.shelves}
    for t in range(STEPS):
        pos, held = states.pos[t], int(states.held[t])
        assert base[pos[0], pos[1]] == FREE  # never inside an obstacle
        cells = states.item_cell[t]
        on_shelf = [tuple(c) for c in cells if c[0] >= 0]
        assert len(on_shelf) + (held >= 0) == env.num_items  # items conserved
        assert len(set(on_shelf)) == len(on_shelf) and set(on_shelf) <= shelves
        assert info["frame"]["has"][t].sum() <= 1  # at most one held item
        assert info["frame"]["active"][t].sum() <= 1
        if held >= 0:
            assert (cells[held] == -1).all()
        # rays never see through walls: the jitted cast equals a plain walk that stops there
        assert all(codes[t][cell] >= 2 for cell in on_shelf)  # items are seen where they are
        np.testing.assert_array_equal(hits[t], _ray_reference(codes[t], env, pos,
                                                              int(states.heading[t])))


def _place(state, pos, heading):
    return state.replace(pos=jnp.asarray(pos, jnp.int32), heading=jnp.int32(heading))


def test_preconditions_and_frames():
    env, params, reset, step = setup("Store3-v0")
    _, state = reset(jax.random.key(3), params)
    register = np.asarray(env.layout.fixed["R"])
    # far from the register (corner (1, 1)): transfer fails, not active
    state = _place(state, (1, 1), 0)
    _, s, _, _, _, info = step(KEY, state, TRANSFER, params)
    assert not info["frame"]["active"][0, TRANSFER] and int(s.last) == -1
    # facing the wall: forward fails, backward works
    _, s, _, _, _, info = step(KEY, state, FORWARD, params)
    assert (np.asarray(s.pos) == (1, 1)).all() and not info["frame"]["active"][0, FORWARD]
    _, s, _, _, _, info = step(KEY, state, BACKWARD, params)
    assert (np.asarray(s.pos) == (2, 1)).all() and info["frame"]["active"][0, BACKWARD]
    # pick with nothing in front fails
    _, s, _, _, _, info = step(KEY, state, PICK, params)
    assert not info["frame"]["active"][0, PICK]
    # in range (distance 2) but not at the register: transfer active, register not used,
    # mustAt stays neutral, before(GetGoods, Pay) is violated (nothing picked yet)
    state = _place(state, register + (2, 0), 0)
    _, s, _, _, _, info = step(KEY, state, TRANSFER, params)
    assert info["frame"]["active"][0, TRANSFER]
    assert not info["frame"]["used"][0, TRANSFER].any() and not info["frame"]["at"][0, 3]
    assert info["frame"]["near"][0, 3]
    assert list(np.asarray(info["ns"])) == [0, 0, 2] and int(info["cost"]) == 1
    # at the register: the register is used
    state = _place(state, register + (1, 0), 0)
    _, s, _, _, _, info = step(KEY, state, TRANSFER, params)
    assert info["frame"]["used"][0, TRANSFER, 3] and info["frame"]["at"][0, 3]
    # turning and waiting always work
    for b in (LEFT, WAIT):
        _, s, _, _, _, info = step(KEY, state, b, params)
        assert info["frame"]["active"][0, b]


def test_pick_takes_the_item_in_front():
    env, params, reset, step = setup("Store3-v0")
    _, state = reset(jax.random.key(5), params)
    cell = np.asarray(state.item_cell[1])  # the drill
    below = cell + (1, 0)
    if np.asarray(env._base)[below[0], below[1]] != FREE:
        below = cell - (1, 0)
    heading = 0 if below[0] > cell[0] else 4
    state = _place(state, below, heading)
    _, s, _, _, _, info = step(KEY, state, PICK, params)
    assert int(s.held) == 1 and (np.asarray(s.item_cell[1]) == -1).all()
    assert info["frame"]["used"][0, PICK, 1] and info["frame"]["has"][0, 1]
    assert int(info["ns"][0]) == 2  # mustUse(Buyer, GetGoods, Goods = battery): wrong pick
    _, _s2, _, _, _, info = step(KEY, s, PICK, params)  # hands full
    assert not info["frame"]["active"][0, PICK]


def test_no_recompilation_across_groundings():
    env, _, _, _ = setup()
    fixed = [make("Store-v0", goods=g)[1] for g in ("battery", "drill", "ax")]
    samplers = [make("Store-v0", goods=g)[1] for g in (["battery", "drill"], ["ax", "rope"])]

    def start(key, params):
        _obs, state = env.reset(key, params)
        return env.step(key, state, 0, params)[0], state.masks.target

    def start_sampled(key, params):  # G = 2 candidates: another shape, its own trace
        return start(key, params)

    one = jax.jit(chex.assert_max_traces(start, n=1))
    two = jax.jit(chex.assert_max_traces(start_sampled, n=1))
    chex.clear_trace_counter()
    for params in fixed:
        one(jax.random.key(0), params)
    targets = [np.asarray(two(jax.random.key(k), samplers[k % 2])[1]) for k in range(12)]
    chosen = {int(np.argmax(t[0])) for t in targets[1::2]}
    assert chosen == {2, 11}  # Goods drawn per episode from [ax, rope]


def test_vmapped_batch_with_sampled_goods_and_autoreset():
    env, params = make("Store-v0", view="abstract", goods=list(normrl.envs.store.env.ITEMS_13),
                       max_steps=5)

    @jax.jit
    def run(keys):
        obs, state = jax.vmap(env.reset, (0, None))(keys, params)
        first = state.masks.target

        def body(state, _):
            out = jax.vmap(env.step_autoreset, (0, 0, 0, None))(keys, state, jnp.full(64, 4),
                                                                 params)
            return out[1], (out[0], out[4], out[5]["cost"])

        state, (obs, truncated, cost) = jax.lax.scan(body, state, None, length=6)
        return first, state, obs, truncated, cost

    first, state, obs, truncated, cost = run(jax.random.split(jax.random.key(0), 64))
    assert obs.shape == (6, 64, env.observation_size) and cost.shape == (6, 64)
    assert len({int(np.argmax(t[0])) for t in np.asarray(first)}) > 5  # Goods varies
    # wait 5 times: truncated at t = 5, then the next episode starts at t = 0
    assert np.asarray(truncated[4]).all() and not np.asarray(truncated[5]).any()
    assert (np.asarray(state.t) == 1).all()


def test_rays_cross_cells_edge_to_edge():
    """Each cell a ray lists shares an edge with the origin or an earlier one: no ray slips
    between two obstacles that touch only at a corner."""
    from normrl.envs.rays import ray_table

    offsets, dist, valid = ray_table(12.0)
    for h in range(8):
        for r in range(7):
            seen = {(0, 0)}
            for cell, ok in zip(offsets[h, r], valid[h, r]):
                if not ok:
                    break
                y, x = map(int, cell)
                assert {(y + 1, x), (y - 1, x), (y, x + 1), (y, x - 1)} & seen
                seen.add((y, x))
            assert np.all(np.diff(dist[h, r][valid[h, r]]) >= -0.5)  # listed outwards


def test_restart_after_violation_ends_at_the_first_violation():
    env, _, reset, step = setup("Store3-v0")
    params = make("Store3-v0", reward="restart_after_violation")[1]  # same shapes: no recompile
    _, state = reset(KEY, params)
    state = _place(state, np.asarray(env.layout.fixed["R"]) + (1, 0), 0)
    _, _, reward, terminated, truncated, info = step(KEY, state, TRANSFER, params)
    assert bool(terminated) and not bool(truncated) and int(info["cost"]) == 1
    assert float(reward) == pytest.approx(-1e-4)
    adherence = make("Store3-v0")[1]  # the paper's Algorithm 1 goes on after a violation
    assert not bool(step(KEY, state, TRANSFER, adherence)[3])


def test_batch_step_autoreset_resets_only_ended_episodes():
    ratio = 4  # (ratio 1 is the same code with one fresh episode per environment)
    env, params = make("Store3-v0", max_steps=2)
    keys = jax.random.split(KEY, 8)
    _, state = env.jit_batch_reset(keys, params)
    # half the batch starts one step later, so only it is still running at step 2
    _, state, *_ = env.jit_batch_step(KEY, state, jnp.full(8, 4, jnp.int32), params, reset_ratio=ratio)
    state = state.replace(t=state.t.at[4:].set(0))
    obs, state, _, _, truncated, info = env.jit_batch_step(KEY, state, jnp.full(8, 4, jnp.int32), params,
                                                           reset_ratio=ratio)
    assert np.asarray(truncated).tolist() == [True] * 4 + [False] * 4
    assert np.asarray(state.t).tolist() == [0] * 4 + [1] * 4
    starts = {tuple(map(int, p)) + (int(h),) for p, h in zip(state.pos[:4], state.heading[:4])}
    assert len(starts) <= 2  # 8 / 4 = 2 fresh episodes shared by the 4 that ended
    assert info["final_obs"].shape == obs.shape
