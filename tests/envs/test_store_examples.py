"""The store's analysis scripts in scripts/analysis/ measure what they say they measure."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import _load_example

from normrl.train.config import TrainConfig
from normrl.train.evaluate import initial_states, plan_policy
from normrl.train.run import make_env

ANALYSIS = "scripts/analysis"


def first_states(env, params, episodes, seed=0):
    """``initial_states`` as one compiled program (op by op it compiles some 200 small ones)."""
    return jax.jit(lambda params: initial_states(env, params, episodes, seed))(params)


def planned_actions(env, params, episodes, seed=0) -> np.ndarray:
    """int32[E, T]: the planner's action sequence for each evaluation episode (0-padded)."""
    states = first_states(env, params, episodes, seed)
    plans = [env.plan(params, jax.tree.map(lambda x, i=i: x[i], states)).actions
             for i in range(episodes)]
    table = np.zeros((episodes, max(map(len, plans))), dtype=np.int32)
    for i, plan in enumerate(plans):
        table[i, :len(plan)] = plan
    return table


def test_the_searchers_view_is_the_observations_and_it_finds_the_goods():
    example = _load_example("map_aware_search", ANALYSIS)
    env, params = make_env(TrainConfig(env="Store-v0", institution="store", view="abstract"))
    graph = example.PoseGraph(env)
    states = first_states(env, params, 64)
    goods_art = env.institution.arts.index("Goods")
    goods = int(np.argmax(np.asarray(states.masks.target[0, goods_art])))
    shelf_of = {tuple(c): i for i, c in enumerate(graph.shelves.tolist())}
    tags = env.num_arts + 4  # per ray: arts | other item | obstacle | missed | distance
    rng = np.random.default_rng(0)
    poses = rng.integers(0, len(graph.cells) * 8, size=64)
    pos = jnp.asarray(graph.cells[poses // 8], jnp.int32)
    moved = states.replace(pos=pos, heading=jnp.asarray(poses % 8, jnp.int32))
    obs = np.asarray(jax.jit(jax.vmap(env.observe, in_axes=(0, None)))(moved, params))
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
    example = _load_example("paying_distance", ANALYSIS)
    env, params = make_env(TrainConfig(env="Store3-v0", institution="store", view="abstract"))
    episodes = 4
    table = planned_actions(env, params, episodes)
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


def _brute_force_route(moves, discovers, costs, start, weights, length):
    """The best route by trying every route of up to ``length`` moves."""
    best = np.inf
    routes = [(start, ~discovers[start], float((weights * costs[start])[discovers[start]].sum()))]
    for _ in range(length):
        longer = []
        for pose, hidden, spent in routes:
            for nxt in moves[pose]:
                found = hidden & discovers[nxt]
                cost = spent + weights[hidden].sum() + (weights * costs[nxt])[found].sum()
                still = hidden & ~discovers[nxt]
                if still.any():
                    longer.append((nxt, still, cost))
                else:
                    best = min(best, cost)
        routes = longer
    return best


def test_the_best_route_is_the_best_of_every_route_on_a_small_graph():
    example = _load_example("search_bound", ANALYSIS)
    rng = np.random.default_rng(3)
    for _ in range(5):
        poses, cells = 6, 4
        moves = [[(p + 1) % poses, (p - 1) % poses] + ([(p + 3) % poses] if p % 2 else [])
                 for p in range(poses)]
        discovers = rng.random((poses, cells)) < 0.3
        discovers[rng.integers(0, poses, cells), np.arange(cells)] = True
        dist = example.pose_distances(moves)
        # costs that change by at most one per move, as the store's informed costs do
        costs = (dist[:, :, None] + rng.integers(1, 6, (1, poses, cells))).min(axis=1)
        weights = rng.uniform(0.5, 2.0, cells)
        start = int(rng.integers(poses))
        value, exact = example.best_route(moves, discovers, costs, start, weights)
        assert exact
        assert value == pytest.approx(_brute_force_route(moves, discovers, costs, start,
                                                         weights, length=10))


def test_the_bound_is_below_the_greedy_searcher_and_its_costs_are_the_planners():
    search, bound = _load_example("map_aware_search", ANALYSIS), _load_example("search_bound", ANALYSIS)
    env, params = make_env(TrainConfig(env="Store-v0", institution="store", view="abstract"))
    graph = search.PoseGraph(env)
    costs = bound.informed_costs(env, graph, bound.pose_distances(graph.moves))
    states = first_states(env, params, 8, seed=5)
    goods_art = env.institution.arts.index("Goods")
    goods = int(np.argmax(np.asarray(states.masks.target[0, goods_art])))
    shelf_of = {tuple(c): i for i, c in enumerate(graph.shelves.tolist())}
    for e in range(8):
        state = jax.tree.map(lambda x, e=e: x[e], states)
        start = graph.pose(np.asarray(state.pos), np.asarray(state.heading))
        shelf = shelf_of[tuple(np.asarray(state.item_cell)[goods].tolist())]
        assert costs[start, shelf] == len(env.plan(params, state))
    start = 237  # a start pose whose rays-only search is quick
    weights = 1.0 / costs[start]
    greedy = 0.0
    for shelf in range(len(graph.shelves)):
        steps, pose = search.search(graph, start, shelf)
        greedy += weights[shelf] * (steps + costs[pose, shelf])
    rays, exact = bound.best_route(graph.moves, bound.discovery(graph, None), costs, start,
                                   weights)
    told_more, exact_more = bound.best_route(graph.moves, bound.discovery(graph, 2), costs,
                                             start, weights)
    assert exact and exact_more
    informed = float(len(graph.shelves))  # every cell at its own optimum: ratio 1
    assert informed < told_more <= rays <= greedy


def test_wrong_lifts_counts_the_planners_one_take_of_the_goods_and_a_spinners_other_takes():
    example = _load_example("wrong_lifts", ANALYSIS)
    env, params = make_env(TrainConfig(env="Store3-v0", institution="store", view="abstract"))
    episodes = 4
    table = planned_actions(env, params, episodes)
    _, counts = example.takes(env, params, plan_policy(table), episodes, seed=0)
    np.testing.assert_array_equal(counts[:, 0].sum(axis=1), 1)  # the Goods, once
    np.testing.assert_array_equal(counts[:, 1], 0)  # nothing else
    right, get_goods = 3, env.action_names.index("GetGoods")
    spin = lambda obs, key, t: jnp.full(obs.shape[0], jnp.where(t % 2 == 0, right, get_goods))
    _, counts = example.takes(env, params, spin, 64, seed=0)
    assert counts[:, 1].sum() > 0  # it takes whatever it faces
    assert (counts.sum(axis=(1, 2)) <= 1).all()  # once: then its hands are full
