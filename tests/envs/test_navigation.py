"""NavigationActions: approach actions that walk shortest paths to an art's nearest object,
in the stores and the factory yard, with the wrapped environment's actions left as they are."""

from __future__ import annotations

import dataclasses
from collections import deque

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from normrl.cli import main
from normrl.envs.lattice import DIRECTIONS
from normrl.envs.navigation import FAR, NavigationActions, distance_field
from normrl.envs.registry import make
from normrl.errors import NormrlError
from normrl.train.config import TrainConfig
from normrl.train.run import make_env


def bfs(walkable: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """The reference: breadth-first search from every goal cell, 8-connected."""
    distance = np.full(walkable.shape, FAR)
    queue = deque()
    for cell in zip(*np.nonzero(goal & walkable)):
        distance[cell] = 0
        queue.append(cell)
    while queue:
        y, x = queue.popleft()
        for dy, dx in DIRECTIONS:
            n = (y + dy, x + dx)
            if (0 <= n[0] < walkable.shape[0] and 0 <= n[1] < walkable.shape[1]
                    and walkable[n] and distance[n] == FAR):
                distance[n] = distance[y, x] + 1
                queue.append(n)
    return distance


def test_the_distance_field_is_breadth_first_search():
    rng = np.random.default_rng(0)
    field = jax.jit(distance_field)
    for _ in range(20):
        walkable = rng.random((9, 13)) < 0.7
        goal = rng.random((9, 13)) < 0.03
        np.testing.assert_array_equal(field(jnp.asarray(walkable), jnp.asarray(goal)),
                                      bfs(walkable, goal))


def test_approach_actions_come_after_the_wrapped_ones_which_pass_through():
    env, params = make("Store-v0", institution="store", view="abstract")
    nav = NavigationActions(env)
    assert nav.action_names == env.action_names + (
        "approach Goods", "approach PayPlace", "approach ExitPlace")
    assert nav.num_actions == env.num_actions + 3
    key = jax.random.key(1)
    _, state = jax.jit(nav.reset)(key, params)
    ours_step, their_step = jax.jit(nav.step), jax.jit(env.step)
    for action in range(env.num_actions):
        ours = ours_step(key, state, jnp.int32(action), params)
        theirs = their_step(key, state, jnp.int32(action), params)
        for a, b in zip(jax.tree.leaves(ours), jax.tree.leaves(theirs)):
            np.testing.assert_array_equal(a, b)


def _front_object(world, state):
    """The object in the cell the robot faces (-1: none), from the world's map."""
    _, objects = world.navigation_map(state)
    front = state.pos + jnp.asarray(DIRECTIONS)[state.heading]
    height, width = objects.shape[1:]
    inside = (front >= 0).all() & (front[0] < height) & (front[1] < width)
    there = objects[:, jnp.clip(front[0], 0, height - 1), jnp.clip(front[1], 0, width - 1)]
    return jnp.where(inside & there.any(), jnp.argmax(there), -1)


def scripted(nav, env):
    """Approach each act's art until its object is in front, then perform the act; acts in
    the institution's order, each once."""
    names = {n: i for i, n in enumerate(nav.action_names)}
    world = env.unwrapped
    stages = [("GetGoods", "Goods"), ("Pay", "PayPlace"), ("Exit", "ExitPlace")]
    stages = [s for s in stages if s[0] in env.institution.acts]

    def act(state):
        w = nav.unwrapped_state(state)
        action, chosen = jnp.int32(names["wait"]), jnp.bool_(False)
        for name, art in stages:
            behavior = jnp.argmax(state.masks.act[env.institution.acts.index(name)])
            grounded = state.masks.target[env.institution.arts.index(art)].astype(bool)
            front = _front_object(world, w)
            ready = (front >= 0) & grounded[jnp.maximum(front, 0)] & ~getattr(
                w, "busy", jnp.bool_(False))
            here = jnp.where(ready, names[name], names[f"approach {art}"])
            take = ~chosen & ~w.executed[behavior]
            action, chosen = jnp.where(take, here, action), chosen | take
        return action
    return act


@pytest.mark.parametrize("env_id,institution", [
    ("Store-v0", "store"), ("StoreVariedExit-v0", "store"), ("FactoryYard-v0", "store"),
    ("FactoryYard-v0", "store-basic")])
def test_approaching_each_art_in_turn_fulfils_every_norm(env_id, institution):
    env, params = make(env_id, institution=institution, view="abstract",
                       reward="restart_after_violation")
    nav = NavigationActions(env)
    act = jax.vmap(scripted(nav, env))
    episodes = 32

    @jax.jit
    def play(key):
        _, state = jax.vmap(nav.reset, (0, None))(jax.random.split(key, episodes), params)

        def step(carry, key):
            state, done, final = carry
            _, new, _, terminated, truncated, _ = jax.vmap(nav.step, (0, 0, 0, None))(
                jax.random.split(key, episodes), state, act(state), params)
            ended = ~done & (terminated | truncated)
            final = jnp.where(ended[:, None], new.ns, final)
            keep = lambda n, o: jnp.where(done.reshape((-1,) + (1,) * (n.ndim - 1)), o, n)
            return (jax.tree.map(keep, new, state), done | ended, final), None

        init = (state, jnp.zeros(episodes, bool), state.ns)
        (_, done, final), _ = jax.lax.scan(step, init, jax.random.split(key, 400))
        return done, final

    done, final = play(jax.random.key(3))
    assert np.asarray(done).all()
    np.testing.assert_array_equal(np.asarray(final), 1)  # every norm fulfilled, every episode


def test_approach_actions_need_a_lattice_world_in_the_abstract_view():
    with pytest.raises(ValueError, match="abstract view"):
        NavigationActions(make("Store-v0", view="standard")[0])
    with pytest.raises(ValueError, match="navigation map"):
        NavigationActions(make("Market-v0", view="abstract")[0])


def test_a_navigation_run_records_it_and_the_yard_is_played_with_the_same_actions():
    config = dataclasses.replace(TrainConfig(env="StoreVaried-v0", institution="store-basic",
                                             view="abstract"), navigation=True)
    env, _ = make_env(config)
    assert isinstance(env, NavigationActions)
    assert TrainConfig.from_json(config.to_json()).navigation
    yard, _ = make_env(dataclasses.replace(config, env="FactoryYard-v0"))
    assert yard.action_names == env.action_names
    with pytest.raises(NormrlError, match="--navigation: .*navigation map"):
        make_env(dataclasses.replace(config, env="Market-v0", institution="market"))


def test_the_cli_refuses_navigation_in_the_standard_view_in_one_line(tmp_path, capsys):
    out = tmp_path / "run"
    status = main(["train", "--env", "Store3-v0", "--view", "standard", "--navigation",
                   "--steps", "1000", "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1 and "--navigation" in err[0], err
    assert not out.exists()


def test_the_front_cell_is_what_the_middle_ray_sees_first_on_a_straight_heading():
    from normrl.envs.navigation import FrontCellObservation

    for env_id in ("Store-v0", "FactoryYard-v0"):
        env, params = make(env_id, institution="store", view="abstract")
        front = FrontCellObservation(env)
        world = env.unwrapped
        tags = front.observation_size - env.observation_size
        assert tags == world.num_arts + 2
        rays = world.NUM_RAYS
        seen_diagonal_miss = False
        reset, plain = jax.jit(front.reset), jax.jit(env.reset)
        for i in range(40):
            obs, state = reset(jax.random.key(i), params)
            inner, ours = np.asarray(obs[:-tags]), np.asarray(obs[-tags:])
            np.testing.assert_array_equal(inner, plain(jax.random.key(i), params)[0])
            per_ray = inner[:rays * (tags + 2)].reshape(rays, tags + 2)
            middle = per_ray[rays // 2]
            adjacent = middle[-1] * 12.0 < 1.5  # hit at distance 1
            heading = int(env.unwrapped_state(state).heading)
            if heading % 2 == 0:
                np.testing.assert_array_equal(ours, middle[:tags] if adjacent else 0.0)
            elif ours.any() and not (adjacent and (middle[:tags] == ours).all()):
                seen_diagonal_miss = True
        assert seen_diagonal_miss or env_id == "Store-v0"


def test_the_front_cell_names_the_box_a_lift_would_take():
    from normrl.envs.navigation import FrontCellObservation

    env, params = make("FactoryYard-v0", institution="store-basic", view="abstract")
    front = FrontCellObservation(NavigationActions(env))
    _, state = jax.jit(front.reset)(jax.random.key(0), params)
    world_state = front.unwrapped_state(state)
    front_tags = jax.jit(front.front_tags)
    boxes = np.asarray(env.unwrapped.belt_boxes(world_state))
    for cell, kind in enumerate(boxes[:14]):  # belt cells from column 1, left to right
        below = world_state.replace(pos=jnp.array([3, cell + 1]), heading=jnp.int32(0))
        tags = np.asarray(front_tags(state.replace(inner=below)))
        expected = [0, 0, 0, 1] if kind == 0 else ([1, 0, 0, 0] if kind == 1 else [0, 0, 1, 0])
        np.testing.assert_array_equal(tags, expected)  # Goods | PayPlace | other item | obstacle


def test_approach_actions_for_some_arts_only():
    env, params = make("Store-v0", institution="store", view="abstract")
    full = NavigationActions(env)
    some = NavigationActions(env, ("ExitPlace",))
    assert some.action_names == env.action_names + ("approach ExitPlace",)
    key = jax.random.key(2)
    _, state = jax.jit(some.reset)(key, params)
    np.testing.assert_array_equal(jax.jit(some.primitive)(state, jnp.int32(env.num_actions)),
                                  jax.jit(full.primitive)(state, jnp.int32(env.num_actions + 2)))
    with pytest.raises(ValueError, match="'Door' is not an art of Store"):
        NavigationActions(env, ("Door",))
    with pytest.raises(NormrlError, match="--approach .* add --navigation"):
        TrainConfig(env="Store-v0", view="abstract", approach=("Goods",)).validate()
