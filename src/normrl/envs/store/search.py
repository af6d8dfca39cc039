"""Search actions for a store with a fixed floor plan: one ``go to <Art>`` action per art,
a skill that knows the map but not where the items stand.

A ``go to <Art>`` action takes one step (forward, backward, a turn, or a wait) on a
shortest route, counted in the store's own steps (a turn is one), towards a pose from which
the art's act uses its object: facing an item or the door, beside the register. Of those
poses it walks to the one from which the rest of the way is shortest: the way to the art,
then on to the register and door arts that the institution's ``before`` norms put after it
(``before(GetGoods, Pay)`` sends the robot to the side of the Goods nearest the register).

- The register and the door are on the map, so their art is approached at once.
- An item is approached only once a ray of this episode has shown it on its shelf cell.
- Until then the action searches: it walks to the pose whose rays show the most shelf cells
  that may still hold one of the art's items per step of the way there, counting the pose
  after it too (of the few best first poses, the one whose best second pose makes the best
  pair), and looks again once it is there. A shelf cell may hold one while no ray has shown
  it and the observation's ``near`` bit of the art has not ruled it out (the bit is off: no
  cell within the near radius holds one; on: one of those does).
- Held items, and arts whose items are all held, make the action a wait.

Everything the skill uses is the map, the robot's pose and what the episode's observations
showed, so a robot that knows the map could keep it itself; the policy still chooses every
act, and when to go where. The placement is a uniform draw, so whatever has been seen every
cell that may still hold the item is equally likely: the best search is one route, and this
greedy rule is an approximation of it (``notes/exp4-length-bound.md``). It is not the paper's
action set::

    env = SearchActions(normrl_env)          # actions: movement, acts, go to <Art>...
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import shortest_path

from normrl.envs.lattice import DIRECTIONS, FREE
from normrl.envs.navigation import episode_masks
from normrl.envs.store.shelf_map import shelf_hits
from normrl.envs.wrappers import ObservationWrapper
from normrl.functional.base import Environment

FAR = np.int16(1 << 14)  # the distance between poses with no route between them
STEPS = ("forward", "backward", "left", "right")  # the moves of the pose graph
LOOKAHEAD = 8  # first poses of the search looked beyond (1.44 -> 1.42 x the optimum, scripted)


class SearchState(NamedTuple):
    inner: Any  # the wrapped environment's state
    open: jax.Array  # bool[A, S]: shelf cells that may still hold one of the art's items
    shown: jax.Array  # bool[A, S]: a ray showed one of the art's items on the shelf cell
    goal: jax.Array  # int32[A]: the pose each art's search walks to (-1: choose one)


class PoseGraph(NamedTuple):
    """The robot's poses (floor cell, heading) of a fixed floor plan, as numpy constants."""

    cells: np.ndarray  # int32[P, 2]: pose p stands on cells[p] with heading p % 8
    index: np.ndarray  # int32[H, W]: the first pose of a floor cell (-1 elsewhere)
    successor: np.ndarray  # int32[P, 4]: the pose after each of STEPS (itself if blocked)
    distance: np.ndarray  # int16[P, P]: the fewest steps from one pose to another


def pose_graph(base: np.ndarray) -> PoseGraph:
    """The pose graph of a floor plan whose free cells are ``base == FREE``: turns of 45°, and
    moves one cell ahead or back onto a free cell (diagonals need only that cell free)."""
    floor = np.argwhere(base == FREE)
    index = np.full(base.shape, -1, np.int32)
    index[floor[:, 0], floor[:, 1]] = np.arange(len(floor)) * 8
    cells = np.repeat(floor, 8, axis=0).astype(np.int32)
    heading = np.tile(np.arange(8), len(floor))
    step = np.asarray(DIRECTIONS)[heading]
    successor = np.empty((len(cells), len(STEPS)), np.int32)
    pose = np.arange(len(cells))
    height, width = base.shape
    for m, sign in enumerate((1, -1)):
        y, x = (cells + sign * step).T
        inside = (y >= 0) & (y < height) & (x >= 0) & (x < width)
        target = np.where(inside, index[np.clip(y, 0, height - 1), np.clip(x, 0, width - 1)],
                          -1)
        successor[:, m] = np.where(target >= 0, target + heading, pose)
    successor[:, 2] = pose - heading + (heading - 1) % 8
    successor[:, 3] = pose - heading + (heading + 1) % 8
    rows = np.repeat(pose, len(STEPS))
    graph = csr_matrix((np.ones(rows.size), (rows, successor.ravel())),
                       shape=(len(cells), len(cells)))
    distance = shortest_path(graph, method="D", unweighted=True)
    distance = np.where(np.isfinite(distance), distance, FAR).astype(np.int16)
    return PoseGraph(cells, index, successor, distance)


CHAIN = 3  # arts an onward way runs through: the art and the two after it (4^3 tables)


def _chain(after: np.ndarray, art: int) -> tuple[int, ...]:
    """The art and the ones ``before`` norms put after it, at most CHAIN of them."""
    chain = [art]
    while after[chain[-1]] >= 0 and len(chain) < CHAIN:
        chain.append(int(after[chain[-1]]))
    return tuple(chain)


def onward_table(distance: np.ndarray, uses: np.ndarray, length: int) -> np.ndarray:
    """int32[2^F, ..., 2^F (``length`` times), P]: for every choice of the fixed objects
    (F of them, whose use poses are ``uses``, bool[F, P]) that each art of a chain is grounded
    to, a bitmask, the fewest steps from each pose through a use pose of the first art's
    objects, then the next's, and so on; 0 from where an art has none (an art of items, or
    the chain's end: the rest is not known or not needed)."""
    objects = len(uses)
    distance = distance.astype(np.int32)
    table = np.zeros((2 ** objects,) * length + (len(distance),), np.int32)
    for subsets in np.ndindex(*table.shape[:-1]):
        field = np.zeros(len(distance), np.int32)
        for subset in reversed(subsets):
            mask = np.any(uses[[f for f in range(objects) if subset >> f & 1]], axis=0)
            if not mask.any():
                field = np.zeros(len(distance), np.int32)
                continue
            field = np.min(distance[:, mask] + field[mask][None], axis=1)
        table[subsets] = field
    return table


def art_order(institution) -> np.ndarray:
    """int32[A]: the art a ``before`` norm puts right after each art, -1 for none (the first
    such norm; one that would close a cycle is left out)."""
    arts = institution.arts
    after = np.full(len(arts), -1, np.int32)
    for norm in institution.norms:
        if norm.qualifier != "before" or len(norm.triples) != 2:
            continue
        first, then = (t.target for t in norm.triples)
        if first not in arts or then not in arts or after[arts.index(first)] >= 0:
            continue
        art, walk = arts.index(first), arts.index(then)
        while walk >= 0 and walk != art:
            walk = after[walk]
        if walk != art:
            after[art] = arts.index(then)
    return after


class SearchActions(ObservationWrapper):
    """The wrapped store with one ``go to <Art>`` action per art after its own (see the
    module's doc). Observations, rewards and everything else are the wrapped store's; a
    ``go to`` action is performed as the movement action it chooses."""

    OWN = ("env", "_graph", "_sees", "_front", "_shelf_cells", "_moves", "_chebyshev",
           "_fixed", "_front_of_fixed", "_next", "_chains", "_onward_tables")

    def __init__(self, env: Environment):
        super().__init__(env)
        world = env.unwrapped
        if not getattr(world, "FIXED_FLOOR_PLAN", False):
            raise ValueError(f"{world.name} has no fixed floor plan; the search actions need "
                             "one (Store-v0, Store3-v0)")
        if world.view != "abstract":
            raise ValueError("search actions name the institution's arts: they need the "
                             "abstract view")
        names = env.action_names
        self._moves = jnp.asarray([names.index(m) for m in STEPS + ("wait",)], jnp.int32)
        base = np.asarray(world._base)
        graph = pose_graph(base)
        shelves = world.layout.shelves
        hits = shelf_hits(world)[graph.cells[:, 0], graph.cells[:, 1],
                                 np.arange(len(graph.cells)) % 8]  # [P, R]
        sees = np.zeros((len(graph.cells), len(shelves)), bool)
        rows = np.repeat(np.arange(len(graph.cells)), hits.shape[1])
        keep = hits.ravel() >= 0
        sees[rows[keep], hits.ravel()[keep]] = True
        front = graph.cells + np.asarray(DIRECTIONS)[np.arange(len(graph.cells)) % 8]
        self._graph = PoseGraph(*(jnp.asarray(a) for a in graph))
        self._sees = jnp.asarray(sees, jnp.float32)  # [P, S]: the shelf cells rays show
        self._front = jnp.asarray(  # [P, S]: facing the shelf cell
            np.all(front[:, None] == shelves[None], axis=-1), jnp.float32)
        self._chebyshev = jnp.asarray(np.max(np.abs(graph.cells[:, None] - shelves[None]),
                                             axis=-1))  # [P, S]
        self._shelf_cells = jnp.asarray(shelves, jnp.int32)
        register, door = world.layout.fixed["R"], world.layout.fixed["D"]
        self._fixed = jnp.asarray([world.register_obj, world.door_obj], jnp.int32)
        distance = np.max(np.abs(graph.cells - np.asarray(register)), axis=1)
        self._front_of_fixed = jnp.asarray(np.stack([  # [2, P]: the poses that use each
            distance == 1, np.all(front == np.asarray(door), axis=1)]), jnp.float32)
        self._next = art_order(env.institution)
        self._chains = tuple(_chain(self._next, art) for art in range(len(self._next)))
        uses = np.asarray(self._front_of_fixed) > 0
        self._onward_tables = tuple(jnp.asarray(onward_table(graph.distance, uses, len(chain)))
                                    for chain in self._chains)
        self.name = f"{env.name}, search"

    @property
    def num_actions(self) -> int:
        return self.env.num_actions + len(self.env.institution.arts)

    @property
    def action_names(self) -> tuple[str, ...]:
        return tuple(self.env.action_names) + tuple(f"go to {a}"
                                                    for a in self.env.institution.arts)

    def _arts_of(self, state) -> jax.Array:
        """bool[A, O]: the objects each art is grounded to in this episode."""
        return episode_masks(state).target[:len(self.env.institution.arts)].astype(bool)

    def _pose(self, world_state) -> jax.Array:
        return (self._graph.index[world_state.pos[0], world_state.pos[1]]
                + world_state.heading)

    def _look(self, state, params, open_, shown):
        """The memory after the observation of ``state``: what the rays showed, and what the
        near bit of each art rules in or out."""
        world = self.env.unwrapped
        world_state = self.env.unwrapped_state(state)
        pose = self._pose(world_state)
        seen = self._sees[pose] > 0
        arts = self._arts_of(state)  # [A, O]
        grounded = arts[:, :world.num_items]
        art_holds = jnp.any(grounded[:, :, None] & self._on_shelf(world_state)[None],
                            axis=1)  # [A, S]
        _, near, _ = world.relations(world_state, params)
        art_near = jnp.any(arts & near[None], axis=1)
        within = self._chebyshev[pose] <= params.near_radius  # [S]
        open_ = open_ & ~seen & jnp.where(art_near[:, None], within, ~within)
        shown = jnp.where(seen[None], art_holds, shown)
        return open_, shown

    def _on_shelf(self, world_state) -> jax.Array:
        """bool[I, S]: the shelf cell each item stands on."""
        return jnp.all(world_state.item_cell[:, None] == self._shelf_cells[None], axis=-1)

    def _goals(self, state: SearchState, art: jax.Array):
        """(bool[P]: the poses from which the art's act uses a known object; bool[S]: the
        shelf cells on which one of the art's items still stands)."""
        world = self.env.unwrapped
        grounded = self._arts_of(state.inner)[art]  # [O]
        on_shelf = self._on_shelf(self.env.unwrapped_state(state.inner))
        still = jnp.any(on_shelf & grounded[:world.num_items, None], axis=0)  # [S]
        known = (state.shown[art] & still).astype(jnp.float32)
        fixed = grounded[self._fixed].astype(jnp.float32)
        return (self._front @ known + fixed @ self._front_of_fixed) > 0, still

    def _route(self, state: SearchState, art: jax.Array):
        """(the step towards the art's use: an index into STEPS, or len(STEPS) to wait; the
        art's new search goal)."""
        pose = self._pose(self.env.unwrapped_state(state.inner))
        graph = self._graph
        goals, still = self._goals(state, art)
        onward = self._onward(state.inner)[art]
        after = graph.distance[graph.successor[pose]].astype(jnp.int32)  # [4, P]
        to_goal = jnp.min(jnp.where(goals[None], after + onward[None], FAR), axis=1)
        arrived = self._arrived(goals, onward, pose)
        approach = jnp.where(arrived, len(STEPS), jnp.argmin(to_goal))

        # searching: the pose with the most possible cells in sight per step, looking one
        # pose further (the LOOKAHEAD best first poses, each with its best second), kept as
        # the goal while it still shows a possible cell
        possible = (state.open[art] & still.any()).astype(jnp.float32)  # [S]
        gain = self._sees @ possible  # [P]
        depth = graph.distance[pose].astype(jnp.float32)
        rate = jnp.where((gain > 0) & (depth > 0) & (depth < FAR), gain / depth, -1.0)
        _, first = jax.lax.top_k(rate, LOOKAHEAD)
        gain2 = (possible[None] * (1 - self._sees[first])) @ self._sees.T  # [k, P]
        depth2 = graph.distance[first].astype(jnp.float32)
        pair = (gain[first][:, None] + gain2) / (depth[first][:, None] + depth2)
        pair = jnp.where((gain2 > 0) & (depth2 > 0) & (depth2 < FAR), pair, -1.0)
        best = first[jnp.argmax(jnp.maximum(rate[first], pair.max(axis=1)))]
        goal = state.goal[art]
        keep = (goal >= 0) & (goal != pose) & (gain[jnp.maximum(goal, 0)] > 0)
        goal = jnp.where(keep, goal, jnp.where(rate.max() > 0, best, -1))
        search = jnp.where(goal >= 0, jnp.argmin(after[:, jnp.maximum(goal, 0)]), len(STEPS))
        move = jnp.where(goals.any(), approach, search)
        return move, jnp.where(goals.any(), -1, goal)

    def _onward(self, inner) -> jax.Array:
        """int32[A, P]: from each pose, the fewest steps through the register and door arts
        the ``before`` norms put after each art (0: none, or an art of items), read from the
        tables the wrapper computed for every grounding of those arts."""
        subsets = self._arts_of(inner)[:, self._fixed].astype(jnp.int32) @ (
            2 ** jnp.arange(len(self._fixed)))  # [A]: each art's fixed objects, as bits
        through = jnp.stack([table[tuple(subsets[a] for a in chain)]
                             for table, chain in zip(self._onward_tables, self._chains)])
        after = jnp.asarray(self._next)
        return jnp.where(after[:, None] >= 0, through[jnp.maximum(after, 0)], 0)

    def _arrived(self, goals, onward, pose) -> jax.Array:
        """Whether the robot stands at one of ``goals`` (the poses where an art's act uses a
        known object) from which the rest of the way (``onward``) is shortest."""
        rest = jnp.min(jnp.where(goals, self._graph.distance[pose].astype(jnp.int32) + onward,
                                 FAR))
        return goals[pose] & (onward[pose] <= rest)

    def arrived(self, state: SearchState) -> jax.Array:
        """bool[A]: whether the robot stands where each art's ``go to`` ends: where the art's
        act uses a known object, at the pose from which the rest of the way is shortest."""
        pose = self._pose(self.env.unwrapped_state(state.inner))
        arts = jnp.arange(len(self.env.institution.arts))
        goals, _ = jax.vmap(self._goals, (None, 0))(state, arts)
        return jax.vmap(self._arrived, (0, 0, None))(goals, self._onward(state.inner), pose)

    def _observe(self, obs, state: SearchState):
        return jnp.concatenate([obs, self.arrived(state).astype(obs.dtype)])

    @property
    def observation_size(self) -> int:
        return self.env.observation_size + len(self.env.institution.arts)

    def start(self, inner, params) -> SearchState:
        """The state of an episode that starts in the wrapped state ``inner``: nothing seen
        yet but what its first observation shows."""
        arts, shelves = len(self.env.institution.arts), self._sees.shape[1]
        open_, shown = self._look(inner, params, jnp.ones((arts, shelves), bool),
                                  jnp.zeros((arts, shelves), bool))
        return SearchState(inner, open_, shown, jnp.full(arts, -1, jnp.int32))

    def reset(self, key, params):
        obs, inner = self.env.reset(key, params)
        state = self.start(inner, params)
        return self._observe(obs, state), state

    def step(self, key, state: SearchState, action, params):
        own = self.env.num_actions
        art = jnp.clip(action - own, 0, len(self.env.institution.arts) - 1)
        move, goal = self._route(state, art)
        primitive = jnp.where(action < own, action, self._moves[move]).astype(jnp.int32)
        goals = jnp.where(action < own, state.goal, state.goal.at[art].set(goal))
        obs, inner, reward, terminated, truncated, info = self.env.step(key, state.inner,
                                                                        primitive, params)
        open_, shown = self._look(inner, params, state.open, state.shown)
        state = SearchState(inner, open_, shown, goals)
        return self._observe(obs, state), state, reward, terminated, truncated, info
