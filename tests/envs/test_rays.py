"""The fast ray sensor (``RayCaster``: tables of the static world plus the cells that change)
equals the literal one (``cast_rays``: write every object into the grid, walk every ray) on
every cell and heading of every environment, with objects present, taken and moving."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from normrl.envs.lattice import FREE, cast_rays
from normrl.envs.registry import make


def _all_poses(shape):
    ys, xs, hs = np.meshgrid(np.arange(shape[0]), np.arange(shape[1]), np.arange(8),
                             indexing="ij")
    return (jnp.asarray(np.stack([ys.ravel(), xs.ravel()], -1), jnp.int32),
            jnp.asarray(hs.ravel(), jnp.int32))


def _compare(fast, literal, pos, heading):
    got = jax.vmap(fast)(pos, heading)
    want = jax.vmap(literal)(pos, heading)
    np.testing.assert_array_equal(np.asarray(got[0]), np.asarray(want[0]))
    np.testing.assert_allclose(np.asarray(got[1]), np.asarray(want[1]), rtol=0, atol=1e-6)
    return np.asarray(want[0])


@pytest.mark.parametrize("env_id", ["Store3-v0", "Store-v0"])
def test_store_rays_equal_the_literal_sensor(env_id):
    env, params = make(env_id)
    pos, heading = _all_poses(env._base.shape)
    for seed in range(3):
        _, state = env.reset(jax.random.key(seed), params)
        item_cell = state.item_cell.at[seed].set(-1)  # one item taken (absent)
        codes = env.codes(item_cell)
        seen = _compare(
            lambda p, h: env._caster.cast(p, h, item_cell, env._item_codes),
            lambda p, h: cast_rays(env._rays, env._caster.ray_length, codes, p, h), pos, heading)
        assert (seen >= 2).any(), "some ray must see an item or a fixed object"
    # a taken item is nowhere: not even in the far corner, where a wrapped index would put it
    assert int(env.codes(item_cell)[-1, -1]) == int(env._base[-1, -1])


def test_market_rays_see_items_and_the_other_robot():
    env, params = make("Market-v0", items=3)
    pos, heading = _all_poses(env._base.shape)
    _, state = env.reset(jax.random.key(0), params)
    item_cell = state.item_cell.at[0].set(-1)
    for robots in (state.pos, state.pos.at[1].set(state.pos[0] + jnp.array([0, 2]))):
        cells, codes = env.sensed(state.replace(item_cell=item_cell, pos=robots))
        grid = env.codes(item_cell, robots)
        free = np.asarray(grid)[np.asarray(pos)[:, 0], np.asarray(pos)[:, 1]] == FREE
        seen = _compare(lambda p, h: env._caster.cast(p, h, cells, codes),
                        lambda p, h: cast_rays(env._rays, env._caster.ray_length, grid, p, h),
                        pos[free], heading[free])
        robot_codes = np.asarray(2 + env._robot_obj)
        assert np.isin(seen, robot_codes).any(), "some ray must see a robot"


def test_factory_rays_see_boxes_on_the_belt():
    env, params = make("FactoryYard-v0")
    pos, heading = _all_poses(env._base.shape)
    for seed in range(3):
        _, state = env.reset(jax.random.key(seed), params)
        for _ in range(seed * 5):  # let the belt move
            _, state, *_ = env.step(jax.random.key(seed), state, 0, params)
        boxes = env.belt_boxes(state)
        cells = jnp.where((boxes > 0)[:, None], env._belt, -1)
        grid = env.codes(state)
        _compare(lambda p, h: env._caster.cast(p, h, cells, boxes + 1),
                 lambda p, h: cast_rays(env._rays, env._caster.ray_length, grid, p, h),
                 pos, heading)
        assert int((boxes > 0).sum()) > 0
