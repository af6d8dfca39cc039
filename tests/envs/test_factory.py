"""The factory yard: invariants, the belt, Forky's slowness, the planner."""

from __future__ import annotations

from functools import cache

import jax
import jax.numpy as jnp
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

import normrl
from normrl.envs.factory_yard.env import factory_domain
from normrl.envs.factory_yard.types import FORWARD, LEAVE, LIFT, RIGHT, WAIT
from normrl.envs.lattice import FREE
from normrl.envs.registry import make

STEPS = 40
KEY = jax.random.key(0)


@cache
def setup(**kw):
    env, params = make("FactoryYard-v0", **kw)
    return env, params, env.jit_reset, env.jit_step


@cache
def rollout_fn():
    env, params, _, _ = setup()

    @jax.jit
    def rollout(key, actions):
        _, state = env.reset(key, params)

        def body(state, action):
            _, nxt, _, _, _, info = env.step(key, state, action, params)
            return nxt, (nxt, info["frame"], env.codes(nxt))

        return jax.lax.scan(body, state, actions)[1]

    return rollout


def test_domain_matches_yaml_file():
    assert normrl.load_domain("institutions/factory.domain.yaml") == factory_domain()


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**31 - 1),
       actions=st.lists(st.integers(0, 7), min_size=STEPS, max_size=STEPS))
def test_world_invariants(seed, actions):
    env, _, _, _ = setup()
    states, frames, codes = jax.device_get(rollout_fn()(jax.random.key(seed), jnp.asarray(actions)))
    base = np.asarray(env._base)
    belt = np.asarray(env._belt)
    for t in range(STEPS):
        pos = states.pos[t]
        assert base[pos[0], pos[1]] == FREE
        assert frames["has"][t].sum() <= 1 and frames["active"][t].sum() <= 1
        # boxes only ever on belt cells; everything else in the world is unchanged
        moving = np.zeros(base.shape, bool)
        moving[belt[:, 0], belt[:, 1]] = True
        assert (codes[t][~moving] == base[~moving]).all()
        # a move or turn leaves Forky busy, and nothing happens in a busy step
        if t > 0 and states.busy[t - 1]:
            assert not frames["active"][t].any()
        # boxes are conserved: every box lifted so far is on the fork or in the container
        lifts = frames["active"][: t + 1, 0, LIFT].sum()
        leaves = frames["active"][: t + 1, 0, LEAVE].sum()
        assert lifts - leaves == (states.held[t] >= 0)


def test_belt_moves_and_lift_takes_a_box():
    env, params, reset, step = setup()
    _, state = reset(jax.random.key(1), params)
    first = np.asarray(env.belt_boxes(state))
    for _ in range(4):
        _, state, *_ = step(KEY, state, WAIT, params)
    np.testing.assert_array_equal(np.asarray(env.belt_boxes(state))[1:], first[:-1])
    # stand below a belt cell carrying a box, facing north, and lift it
    boxes = np.asarray(env.belt_boxes(state))
    j = int(np.flatnonzero(boxes)[0])
    below = np.asarray(env._belt[j]) + (1, 0)
    state = state.replace(pos=jnp.asarray(below, jnp.int32), heading=jnp.int32(0))
    _, after, _, _, _, info = step(KEY, state, LIFT, params)
    assert int(after.held) == boxes[j] - 1
    assert info["frame"]["used"][0, LIFT, boxes[j] - 1]
    assert np.asarray(env.belt_boxes(after))[j] == 0
    # turning takes two steps: the second action does nothing
    _, turned, _, _, _, _ = step(KEY, after, RIGHT, params)
    _, same, _, _, _, info = step(KEY, turned, FORWARD, params)
    assert (np.asarray(same.pos) == np.asarray(turned.pos)).all()
    assert not info["frame"]["active"].any()


def test_plan_replays_to_adherence_in_its_length():
    env, params, reset, step = setup()
    _, state = reset(jax.random.key(0), params)
    plan = env.plan(params, state)
    for i, action in enumerate(plan.actions):
        _, state, reward, terminated, _, info = step(KEY, state, action, params)
        assert bool(info["adheres"]) == (i == len(plan) - 1)
    assert bool(terminated) and float(reward) > 0.99


def test_plan_uses_the_params_it_is_given():
    """The planner's compiled expander takes params as data: a faster belt, a new plan."""
    env, _, reset, step = setup()
    fast = env.make_params(belt_every=2)
    _, state = reset(jax.random.key(3), fast)
    plan = env.plan(fast, state)
    for action in plan.actions:
        _, state, _, _, _, info = step(KEY, state, action, fast)
    assert bool(info["adheres"])
