"""ShelfMapObservation: the robot's cell and what its rays have shown it of the shelves."""

from __future__ import annotations

import dataclasses

import jax
import numpy as np
import pytest

from normrl.envs.registry import make
from normrl.envs.store.shelf_map import ShelfMapObservation
from normrl.errors import NormrlError
from normrl.train.config import TrainConfig
from normrl.train.run import make_env


def test_the_map_holds_every_shelf_cell_a_ray_hit_and_where_it_showed_the_goods():
    env, params = make("Store-v0", institution="store", view="abstract")
    mapped = ShelfMapObservation(env)
    world = env.unwrapped
    shelves = [tuple(c) for c in world.layout.shelves.tolist()]
    size, count = env.observation_size, len(shelves)
    assert mapped.observation_size == size + 2 + 2 * count
    goods = world.domain.objects.index(world.DEFAULT_GROUNDING["arts"]["Goods"][0])
    reset, step, observe = jax.jit(mapped.reset), jax.jit(mapped.step), jax.jit(env.observe)
    key = jax.random.key(3)
    obs, state = reset(key, params)
    seen, shown_goods = set(), {}
    actions = np.random.default_rng(0).integers(0, 5, 60)  # moves and turns only
    for t in range(60):
        plain = np.asarray(observe(world_state := mapped.unwrapped_state(state), params))
        np.testing.assert_array_equal(np.asarray(obs[:size]), plain)  # the wrapped obs first
        np.testing.assert_allclose(obs[size:size + 2],
                                   np.asarray(world_state.pos) / np.asarray(world._base.shape))
        # what the world's own ray caster hits, item by item: its cell is the hit shelf cell
        codes, dist = (np.asarray(a) for a in world.ray_hits(world_state))
        item_cell = np.asarray(world_state.item_cell)
        for code in codes[codes >= 2]:
            if code - 2 < world.num_items:  # an item, so a shelf cell
                cell = tuple(item_cell[code - 2])
                seen.add(cell)
                shown_goods[cell] = code - 2 == goods
        memory_seen = obs[size + 2:size + 2 + count] > 0
        memory_goods = obs[size + 2 + count:] > 0
        assert {shelves[i] for i in np.flatnonzero(memory_seen)} >= seen
        for cell, is_goods in shown_goods.items():
            assert memory_goods[shelves.index(cell)] == is_goods
        assert memory_goods.sum() <= 1 and not (memory_goods & ~memory_seen).any()
        key, step_key = jax.random.split(key)
        action = actions[t]
        obs, state, *_ = step(step_key, state, action, params)
    assert len(seen) > 3 and any(shown_goods.values())  # the walk saw items, the Goods too
    fresh, _ = reset(key, params)  # a new episode remembers only its first frame's rays
    assert 0 < np.asarray(fresh[size + 2:size + 2 + count]).sum() <= world.NUM_RAYS


def test_the_training_config_builds_it_and_refuses_what_it_cannot_map():
    config = TrainConfig(env="Store3-v0", institution="store-basic", shelf_map=True)
    env, _ = make_env(config)
    assert isinstance(env, ShelfMapObservation)
    assert TrainConfig.from_json(config.to_json()).shelf_map
    with pytest.raises(NormrlError, match="drop --frame-stack"):
        dataclasses.replace(config, frame_stack=2).validate()
    with pytest.raises(NormrlError, match="abstract view"):
        make_env(dataclasses.replace(config, view="standard"))
