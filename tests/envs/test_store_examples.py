"""The store's analysis scripts in examples/ measure what they say they measure."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from conftest import _load_example

from normrl.train.config import TrainConfig
from normrl.train.evaluate import initial_states, plan_policy
from normrl.train.run import make_env


def test_the_searchers_view_is_the_observations_and_it_finds_the_goods():
    example = _load_example("map_aware_search")
    env, params = make_env(TrainConfig(env="Store-v0", institution="store", view="abstract"))
    graph = example.PoseGraph(env)
    states = initial_states(env, params, 64)
    goods_art = env.institution.arts.index("Goods")
    goods = int(np.argmax(np.asarray(states.masks.target[0, goods_art])))
    shelf_of = {tuple(c): i for i, c in enumerate(graph.shelves.tolist())}
    tags = env.num_arts + 4  # per ray: arts | other item | obstacle | missed | distance
    rng = np.random.default_rng(0)
    poses = rng.integers(0, len(graph.cells) * 8, size=64)
    pos = jnp.asarray(graph.cells[poses // 8], jnp.int32)
    moved = states.replace(pos=pos, heading=jnp.asarray(poses % 8, jnp.int32))
    obs = np.asarray(jax.vmap(env.observe, in_axes=(0, None))(moved, params))
    rays = obs[:, :env.NUM_RAYS * tags].reshape(64, env.NUM_RAYS, tags)
    sees_goods = rays[:, :, goods_art].max(axis=1) > 0
    shelf = [shelf_of[tuple(c)] for c in np.asarray(states.item_cell)[:, goods].tolist()]
    expected = graph.sees[poses, shelf]
    assert expected.any() and not expected.all()  # the check is not vacuous
    np.testing.assert_array_equal(sees_goods, expected)
    for e in range(8):
        start = graph.pose(np.asarray(states.pos[e]), np.asarray(states.heading[e]))
        steps, pose = example.search(graph, start, shelf[e])
        assert graph.sees[pose, shelf[e]]
        assert steps == 0 or not graph.sees[start, shelf[e]]


def test_paying_distance_of_the_planner_is_one_transfer_from_next_to_the_register():
    example = _load_example("paying_distance")
    env, params = make_env(TrainConfig(env="Store3-v0", institution="store", view="abstract"))
    episodes = 4
    states = initial_states(env, params, episodes, seed=0)
    plans = [env.plan(params, jax.tree.map(lambda x, i=i: x[i], states)).actions
             for i in range(episodes)]
    table = np.zeros((episodes, max(map(len, plans))), dtype=np.int32)
    for i, plan in enumerate(plans):
        table[i, :len(plan)] = plan
    adheres, ns, distance, transfers = example.paying_distances(
        env, params, plan_policy(table), episodes, seed=0)
    assert adheres.all() and (ns == 1).all()
    np.testing.assert_array_equal(distance, 1)
    np.testing.assert_array_equal(transfers, 1)
    wait = 4  # abstract action 4: wait, so nobody pays
    _, _, distance, transfers = example.paying_distances(
        env, params, lambda obs, key, t: jnp.full(obs.shape[0], wait), episodes, seed=0)
    np.testing.assert_array_equal(distance, -1)
    np.testing.assert_array_equal(transfers, 0)
