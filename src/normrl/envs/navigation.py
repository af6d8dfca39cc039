"""Navigation actions: one ``approach <Art>`` action per art of the institution, a skill that
hides how the robot moves; and the front cell, an observation of what an act on the object
in front would use.

An approach action takes one movement step (forward, backward, a turn, or a wait) along a
shortest path of the world's floor to a cell beside the nearest object the episode's
grounding maps the art to, and once there turns to face it. The policy still chooses when
to perform each act, so everything the norms judge is its own choice; what it no longer
learns is how to get somewhere, which is what differs most between domains (the store's
shelves and the factory yard's belt, slow moves, moving boxes). Added on top of the abstract
view's actions, whose indices stay as they are::

    env = NavigationActions(normrl_env)      # actions: movement, acts, approach <Art>...

The skill knows the map and where every object is now (a robot's navigation stack, not its
ray sensor): a target that is held, absent or unreachable makes the action a wait.

:class:`FrontCellObservation` ends the observation with the tags of the cell in front (the
view's ray tags; all 0 for floor). Picking, lifting and opening act on that cell, and the
rays do not always show it: on a diagonal heading the middle ray meets the two cells beside
it first, so with both full the robot cannot see what it would pick.

Both read the world's ``navigation_map(state)`` (floor cells and object cells); the
single-agent lattice worlds (the stores and the factory yard) have one.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp

from normrl.envs import views
from normrl.envs.lattice import DIRECTIONS
from normrl.functional.base import Environment, Wrapper

FAR = 1 << 14  # distance of a cell from which no goal cell is reachable
MOVES = ("forward", "backward", "left", "right", "wait")


def _neighbours(grid: jax.Array, fill) -> jax.Array:
    """``[8, H, W]``: each cell's neighbour in each of the 8 headings (``fill`` outside)."""
    height, width = grid.shape
    padded = jnp.pad(grid, 1, constant_values=fill)
    return jnp.stack([padded[1 + dy:1 + dy + height, 1 + dx:1 + dx + width]
                      for dy, dx in DIRECTIONS])


def distance_field(walkable: jax.Array, goal: jax.Array) -> jax.Array:
    """int32[H, W]: the fewest moves (8-connected, over ``walkable`` cells) from each cell to
    a ``goal`` cell; :data:`FAR` where none is reachable."""
    start = jnp.where(goal & walkable, 0, FAR).astype(jnp.int32)

    def relax(carry):
        distance, _, rounds = carry
        nearer = jnp.min(_neighbours(distance, FAR), axis=0) + 1
        new = jnp.where(walkable, jnp.minimum(distance, nearer), FAR)
        return new, jnp.any(new != distance), rounds + 1

    limit = walkable.size
    distance, _, _ = jax.lax.while_loop(lambda c: c[1] & (c[2] < limit), relax,
                                        (start, jnp.bool_(True), jnp.int32(0)))
    return distance


def _circular(steps: jax.Array) -> jax.Array:
    return jnp.minimum(steps % 8, (-steps) % 8)


def approach_move(walkable: jax.Array, targets: jax.Array, pos: jax.Array,
                  heading: jax.Array) -> jax.Array:
    """int32: the move (an index into :data:`MOVES`) that brings a robot at ``pos`` with
    ``heading`` one step nearer to facing a ``targets`` cell from a neighbouring floor cell."""
    goal = jnp.any(_neighbours(targets, False), axis=0) & walkable
    distance = distance_field(walkable, goal)
    height, width = walkable.shape
    cells = pos + jnp.asarray(DIRECTIONS, jnp.int32)
    inside = ((cells >= 0) & (cells < jnp.asarray([height, width]))).all(axis=1)
    y, x = jnp.clip(cells[:, 0], 0, height - 1), jnp.clip(cells[:, 1], 0, width - 1)
    ahead = jnp.where(inside, distance[y, x], FAR)
    target_at = inside & targets[y, x]
    k = jnp.arange(8)
    forward_turns, backward_turns = _circular(k - heading), _circular(k + 4 - heading)
    turns = jnp.minimum(forward_turns, backward_turns)
    best = jnp.argmin(ahead * 5 + turns)  # the nearest cell, then the fewest turns (≤ 2)

    def turn_to(direction):
        return jnp.where((direction - heading) % 8 < 4, MOVES.index("right"),
                         MOVES.index("left"))

    facing = jnp.where(forward_turns[best] <= backward_turns[best], best, (best + 4) % 8)
    move = jnp.where(forward_turns[best] == 0, MOVES.index("forward"),
                     jnp.where(backward_turns[best] == 0, MOVES.index("backward"),
                               turn_to(facing)))
    face = jnp.argmin(jnp.where(target_at, forward_turns, 8))
    at_goal = jnp.where(target_at[heading], MOVES.index("wait"), turn_to(face))
    here = distance[pos[0], pos[1]]
    wait = MOVES.index("wait")
    return jnp.where(here == 0, at_goal, jnp.where(ahead[best] < here, move, wait)).astype(
        jnp.int32)


def episode_masks(state: Any):
    """The episode's grounding, from the first state in the wrapper chain that keeps one."""
    while not (hasattr(state, "masks") and hasattr(state, "monitor")):
        state = state.inner
    return state.masks


def _check_world(env: Environment, what: str):
    world = env.unwrapped
    if getattr(world, "AGENT_AXIS", False) or not hasattr(world, "navigation_map"):
        raise ValueError(f"{world.name} has no navigation map: {what} need a single-agent "
                         "lattice world (a store or the factory yard)")
    return world


class _SameState(Wrapper):
    """A wrapper whose state is the wrapped environment's own (nothing is added to it), so
    planning, rendering and every attribute it does not set are the wrapped one's."""

    OWN: tuple[str, ...] = ("env",)

    def unwrapped_state(self, state):
        return self.env.unwrapped_state(state)

    def plan(self, params, state):
        return self.env.plan(params, state)

    def render(self, state, extra: tuple[str, ...] = ()):
        return self.env.render(state, extra)

    def __getattr__(self, name: str) -> Any:
        if name in self.OWN:
            raise AttributeError(name)
        return getattr(self.env, name)


class NavigationActions(_SameState):
    """The wrapped environment with one ``approach <Art>`` action per art after its own (see
    the module's doc); ``arts`` (default: every art) names the arts that get one. The state, observation, rewards and everything else are the wrapped
    environment's; an approach action is performed as the movement action it chooses."""

    OWN = ("env", "_moves", "_arts", "_art_index")

    def __init__(self, env: Environment, arts: tuple[str, ...] = ()):
        super().__init__(env)
        world = _check_world(env, "approach actions")
        if getattr(world, "view", None) != "abstract":
            raise ValueError("approach actions name the institution's arts: they need the "
                             "abstract view")
        names = env.action_names
        missing = [m for m in MOVES if m not in names]
        if missing:
            raise ValueError(f"{world.name} has no '{missing[0]}' action to navigate with")
        self._moves = jnp.asarray([names.index(m) for m in MOVES], jnp.int32)
        known = tuple(env.institution.arts)
        unknown = [a for a in arts if a not in known]
        if unknown:
            raise ValueError(f"'{unknown[0]}' is not an art of {env.institution.name} "
                             f"({', '.join(known)})")
        self._arts = tuple(arts) or known
        self._art_index = jnp.asarray([known.index(a) for a in self._arts], jnp.int32)
        self.name = f"{env.name}, navigation"

    @property
    def num_actions(self) -> int:
        return self.env.num_actions + len(self._arts)

    @property
    def action_names(self) -> tuple[str, ...]:
        return tuple(self.env.action_names) + tuple(f"approach {a}" for a in self._arts)

    def reset(self, key, params):
        return self.env.reset(key, params)

    def primitive(self, state, action: jax.Array) -> jax.Array:
        """The wrapped environment's action that ``action`` performs in ``state``."""
        own = self.env.num_actions
        art = self._art_index[jnp.clip(action - own, 0, len(self._arts) - 1)]
        world_state = self.env.unwrapped_state(state)
        walkable, objects = self.env.unwrapped.navigation_map(world_state)
        grounded = episode_masks(state).target[art].astype(bool)  # [O]: the art's objects
        targets = jnp.any(objects & grounded[:, None, None], axis=0)
        move = self._moves[approach_move(walkable, targets, world_state.pos,
                                         world_state.heading)]
        return jnp.where(action < own, action, move).astype(jnp.int32)

    def step(self, key, state, action, params):
        return self.env.step(key, state, self.primitive(state, action), params)



class FrontCellObservation(_SameState):
    """The wrapped environment's observation followed by the tags of the cell in front (see
    the module's doc): ``observation_size`` grows by the view's tag count, everything else
    is the wrapped environment's."""

    OWN = ("env", "_tags", "_dirs")

    def __init__(self, env: Environment):
        super().__init__(env)
        world = _check_world(env, "front-cell observations")
        self._tags = views.num_tags(world.view, len(world.domain.objects), world.num_arts)
        self._dirs = jnp.asarray(DIRECTIONS, jnp.int32)
        self.name = f"{env.name}, front cell"

    @property
    def observation_size(self) -> int:
        return self.env.observation_size + self._tags

    def front_tags(self, state) -> jax.Array:
        """float32[T]: the tags of the cell in front in ``state``."""
        world = self.env.unwrapped
        world_state = self.env.unwrapped_state(state)
        walkable, objects = world.navigation_map(world_state)
        table = views.tag_table(world.view, episode_masks(state), world._is_item,
                                world.num_arts)  # [2 + O, T]: floor, obstacle, objects
        height, width = walkable.shape
        front = world_state.pos + self._dirs[world_state.heading]
        inside = ((front >= 0) & (front < jnp.asarray([height, width]))).all()
        y, x = jnp.clip(front[0], 0, height - 1), jnp.clip(front[1], 0, width - 1)
        there = objects[:, y, x] & inside
        tags = jnp.max(jnp.where(there[:, None], table[2:], 0.0), axis=0)
        blocked = ~inside | (~walkable[y, x] & ~there.any())
        return jnp.where(blocked, table[1], tags)

    def reset(self, key, params):
        obs, state = self.env.reset(key, params)
        return jnp.concatenate([obs, self.front_tags(state)]), state

    def step(self, key, state, action, params):
        obs, state, reward, terminated, truncated, info = self.env.step(key, state, action,
                                                                        params)
        return (jnp.concatenate([obs, self.front_tags(state)]), state, reward, terminated,
                truncated, info)
