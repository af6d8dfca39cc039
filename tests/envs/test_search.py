"""SearchActions: "go to <Art>" actions in a store with a fixed floor plan, which search the
shelves without knowing where the items stand and then walk the shortest route to use them."""

from __future__ import annotations

import dataclasses
from collections import deque

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from normrl.cli import main
from normrl.envs.lattice import FREE
from normrl.envs.registry import make
from normrl.envs.store.search import SearchActions, art_order, onward_table, pose_graph
from normrl.institution.model import Norm, Triple
from normrl.train.evaluate import episode_keys, planner_optimum

STAGES = (("GetGoods", "Goods"), ("Pay", "PayPlace"), ("Exit", "ExitPlace"))


def _bfs(base: np.ndarray, start: tuple[int, int, int]) -> dict:
    """Fewest steps from a pose to every pose: turns of 45°, a cell ahead or back if free."""
    from normrl.envs.lattice import DIRECTIONS

    seen, queue = {start: 0}, deque([start])
    while queue:
        y, x, h = pose = queue.popleft()
        dy, dx = DIRECTIONS[h]
        nexts = [(y, x, (h + 1) % 8), (y, x, (h - 1) % 8)]
        for sign in (1, -1):
            cy, cx = y + sign * dy, x + sign * dx
            if 0 <= cy < base.shape[0] and 0 <= cx < base.shape[1] and base[cy, cx] == FREE:
                nexts.append((cy, cx, h))
        for n in nexts:
            if n not in seen:
                seen[n] = seen[pose] + 1
                queue.append(n)
    return seen


def test_the_pose_distances_are_breadth_first_search():
    rng = np.random.default_rng(0)
    for _ in range(3):
        base = np.where(rng.random((6, 7)) < 0.7, FREE, 1)
        graph = pose_graph(base)
        for p in rng.choice(len(graph.cells), 5, replace=False):
            y, x = graph.cells[p]
            reach = _bfs(base, (int(y), int(x), int(p % 8)))
            for q, (qy, qx) in enumerate(graph.cells):
                expected = reach.get((int(qy), int(qx), q % 8))
                got = int(graph.distance[p, q])
                assert got == (expected if expected is not None else 1 << 14)


def _store():
    env, params = make("Store-v0", institution="store", view="abstract",
                       reward="restart_after_violation")
    return env, params, SearchActions(env)


def test_go_to_actions_come_after_the_wrapped_ones_which_pass_through():
    env, params, search = _store()
    assert search.action_names == env.action_names + tuple(
        f"go to {a}" for a in env.institution.arts)
    assert search.observation_size == env.observation_size + len(env.institution.arts)
    key = jax.random.key(0)
    actions = jnp.arange(env.num_actions)
    _, state = search.reset(key, params)
    _, inner = env.reset(key, params)
    every = jax.jit(lambda env, state: jax.vmap(env.step, (None, None, 0, None))(
        key, state, actions, params), static_argnums=0)
    got, want = every(search, state), every(env, inner)
    np.testing.assert_array_equal(got[0][:, :env.observation_size], want[0])
    np.testing.assert_array_equal(got[1].inner.ns, want[1].ns)
    np.testing.assert_array_equal(got[2], want[2])


def scripted(search, env):
    """Go to each act's art until there, then perform the act; acts in order, each once."""
    names = {n: i for i, n in enumerate(search.action_names)}
    institution = env.institution

    def act(state):
        world = search.unwrapped_state(state)
        action, chosen = jnp.int32(names["wait"]), jnp.bool_(False)
        for name, art in STAGES:
            behavior = jnp.argmax(state.inner.masks.act[institution.acts.index(name)])
            arrived = search.arrived(state)[institution.arts.index(art)]
            here = jnp.where(arrived, names[name], names[f"go to {art}"])
            take = ~chosen & ~world.executed[behavior]
            action, chosen = jnp.where(take, here, action), chosen | take
        return action
    return act


def test_going_to_each_art_in_turn_fulfils_every_norm_near_the_searchers_length():
    """Every norm fulfilled; from the step at which a ray shows the Goods, the rest of the
    episode is exactly as long as the planner's shortest from there."""
    env, params, search = _store()
    act = jax.vmap(scripted(search, env))
    goods = env.institution.arts.index("Goods")
    episodes = 64
    keys, _ = episode_keys(0, episodes)  # normrl evaluate's episodes
    batch = lambda mask, x: mask.reshape((-1,) + (1,) * (x.ndim - 1))

    @jax.jit
    def play():
        _, state = jax.vmap(search.reset, (0, None))(keys, params)

        def step(carry, key):
            state, done, final, length, sight, sighted = carry
            _, new, _, terminated, truncated, _ = jax.vmap(search.step, (0, 0, 0, None))(
                jax.random.split(key, episodes), state, act(state), params)
            ended = ~done & (terminated | truncated)
            final = jnp.where(ended[:, None], new.inner.ns, final)
            length = length + ~done
            newly = (sighted < 0) & ~done & new.shown[:, goods].any(axis=-1)
            sighted = jnp.where(newly, length, sighted)
            sight = jax.tree.map(lambda n, o: jnp.where(batch(newly, n), n, o), new, sight)
            keep = lambda n, o: jnp.where(batch(done, n), o, n)
            return (jax.tree.map(keep, new, state), done | ended, final, length, sight,
                    sighted), None

        seen = jnp.where(state.shown[:, goods].any(axis=-1), 0, -1)
        init = (state, jnp.zeros(episodes, bool), state.inner.ns,
                jnp.zeros(episodes, jnp.int32), state, seen)
        (_, done, final, length, sight, sighted), _ = jax.lax.scan(
            step, init, jax.random.split(keys[0], 200))
        return state, done, final, length, sight, sighted

    initial, done, final, length, sight, sighted = play()
    assert np.asarray(done).all()
    np.testing.assert_array_equal(np.asarray(final), 1)  # every norm fulfilled, every episode
    optimum = planner_optimum(search, params)
    length, sighted = np.asarray(length), np.asarray(sighted)
    assert (sighted >= 0).all() and (sighted > 0).mean() > 0.5
    np.testing.assert_array_equal(length - sighted, optimum(sight))
    ratio = length / optimum(initial)
    # above the exact bound for any policy of this observation; the rule takes 1.39 over
    # 1,000 episodes (notes/exp4-short.md)
    assert 1.244 < ratio.mean() < 1.5


def test_the_art_after_each_art_comes_from_the_before_norms():
    env, _, _ = _store()
    arts = env.institution.arts
    after = art_order(env.institution)
    assert [arts[a] if a >= 0 else None for a in after] == ["PayPlace", "ExitPlace", None]
    norm = Norm("before", (Triple("Buyer", "Exit", "ExitPlace"),
                           Triple("Buyer", "GetGoods", "Goods")))
    looped = dataclasses.replace(env.institution, norms=env.institution.norms + (norm,))
    assert list(art_order(looped)) == list(after)  # the norm would close a cycle


def test_the_onward_table_is_the_shortest_way_through_each_chain_of_objects():
    """Brute force on a small random graph: through one use pose of each art in turn."""
    rng = np.random.default_rng(1)
    base = np.where(rng.random((4, 5)) < 0.8, FREE, 1)
    distance = pose_graph(base).distance.astype(np.int64)
    uses = rng.random((2, len(distance))) < 0.1
    table = onward_table(distance, uses, 2)
    poses = lambda subset: [p for p in range(len(distance))
                            if any(subset >> f & 1 and uses[f, p] for f in range(2))]
    for first, second in [(1, 2), (2, 1), (3, 1), (1, 0), (0, 3)]:
        for x in rng.choice(len(distance), 6, replace=False):
            if not poses(first):
                want = 0
            elif not poses(second):
                want = min(distance[x, g] for g in poses(first))
            else:
                want = min(distance[x, g] + distance[g, h] for g in poses(first)
                           for h in poses(second))
            assert table[first, second, x] == want


def test_the_search_does_not_know_where_the_goods_stand():
    """From one start pose, "go to Goods" walks the same way whatever the placement, up to the
    step at which a ray shows the Goods or the near bit turns on."""
    env, params, search = _store()
    world = env.unwrapped
    goods = env.institution.arts.index("Goods")
    placements = 24
    _, inner = jax.vmap(env.reset, (0, None))(jax.random.split(jax.random.key(5), placements),
                                              params)
    pose = inner.inner.pos[0], inner.inner.heading[0]
    inner = inner.replace(inner=inner.inner.replace(
        pos=jnp.broadcast_to(pose[0], inner.inner.pos.shape),
        heading=jnp.broadcast_to(pose[1], inner.inner.heading.shape)))
    state = jax.vmap(search.start, (0, None))(inner, params)
    action = jnp.full(placements, search.action_names.index("go to Goods"))

    def step(state, key):
        world_state = search.unwrapped_state(state)
        informed = ~state.open[:, goods].any(axis=-1) | (state.shown[:, goods].any(axis=-1))
        _, near, _ = jax.vmap(world.relations, (0, None))(world_state, params)
        informed = informed | jnp.any(near & state.inner.masks.target[:, goods].astype(bool),
                                      axis=-1)
        _, new, *_ = jax.vmap(search.step, (0, 0, 0, None))(
            jax.random.split(key, placements), state, action, params)
        return new, (world_state.pos, world_state.heading, informed)

    _, (pos, heading, informed) = jax.lax.scan(step, state, jax.random.split(
        jax.random.key(1), 40))
    pos, heading, informed = map(np.asarray, (pos, heading, informed))
    first = np.where(informed.any(axis=0), informed.argmax(axis=0), len(informed))
    assert first.max() > 3  # most placements stay unknown for a while
    for a in range(placements):
        for b in range(a):
            until = min(first[a], first[b]) + 1  # the step that informs is still the same
            np.testing.assert_array_equal(pos[:until, a], pos[:until, b])
            np.testing.assert_array_equal(heading[:until, a], heading[:until, b])


@pytest.mark.parametrize("env_id", ["StoreVaried-v0", "FactoryYard-v0"])
def test_search_actions_need_a_fixed_floor_plan(env_id):
    env, _ = make(env_id, institution="store", view="abstract")
    with pytest.raises(ValueError, match="no fixed floor plan"):
        SearchActions(env)


def test_the_cli_refuses_search_in_the_standard_view_in_one_line(tmp_path, capsys):
    code = main(["train", "--env", "Store3-v0", "--view", "standard", "--search", "--steps",
                 "1000", "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err and "--search" in err and "abstract" in err, err
    assert not (tmp_path / "run").exists()
