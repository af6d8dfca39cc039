"""How short can a store episode be without knowing where the Goods stands?

The planner's optimum, which ``normrl evaluate`` divides episode lengths by, knows the item
placement. This script plays a scripted searcher that knows the map (walls, shelves, register,
door) but not the placement, and sees what the robot's 7 rays see: it walks to the nearest
pose whose rays reach a shelf cell it has not seen yet, again and again, until a ray hits the
Goods; from there it follows the planner. Its episodes, divided by the optimum, are a
reference for what a policy that sees only its rays can reach. The searcher is greedy, so
it is an upper bound on the best such policy, not a lower one.

    python scripts/analysis/map_aware_search.py --episodes 200
"""

from __future__ import annotations

import argparse
from collections import deque

import jax
import jax.numpy as jnp
import numpy as np

from normrl.envs.lattice import cast_rays
from normrl.envs.store.env import RAY_LENGTH
from normrl.envs.store.generator import FREE
from normrl.envs.store.types import DIRECTIONS
from normrl.train.config import TrainConfig
from normrl.train.evaluate import initial_states, planner_optimum
from normrl.train.run import make_env

SHELF_CODE = 40  # shelf cell i is drawn with code SHELF_CODE + i, above every object's code


class PoseGraph:
    """The robot's poses (floor cell, heading), its moves between them and what each sees."""

    def __init__(self, env):
        base = np.asarray(env._base)
        self.shelves = env.layout.shelves
        codes = base.astype(np.int16)
        codes[self.shelves[:, 0], self.shelves[:, 1]] = SHELF_CODE + np.arange(len(self.shelves))
        self.cells = np.argwhere(base == FREE)
        self.index = {(int(y), int(x), h): i * 8 + h
                      for i, (y, x) in enumerate(self.cells) for h in range(8)}
        self.pose_cells = np.repeat(self.cells, 8, axis=0)  # pose i is cell i // 8, heading i % 8
        pos = jnp.asarray(self.pose_cells, jnp.int32)
        heading = jnp.tile(jnp.arange(8, dtype=jnp.int32), len(self.cells))
        hits, _ = jax.vmap(cast_rays, in_axes=(None, None, None, 0, 0))(
            env._rays, RAY_LENGTH, jnp.asarray(codes), pos, heading)
        hits = np.asarray(hits) - SHELF_CODE
        self.sees = np.zeros((len(pos), len(self.shelves)), bool)  # pose -> shelf cells seen
        for pose, row in enumerate(hits):
            self.sees[pose, row[(row >= 0) & (row < len(self.shelves))]] = True
        self.moves = [self._moves(base, int(y), int(x), h)
                      for y, x in self.cells for h in range(8)]

    def _moves(self, base, y, x, h):
        dy, dx = DIRECTIONS[h]
        out = [self.index[(y, x, (h + 1) % 8)], self.index[(y, x, (h - 1) % 8)]]
        for sign in (1, -1):
            cell = (y + sign * dy, x + sign * dx)
            if base[cell] == FREE:
                out.append(self.index[(*cell, h)])
        return out

    def pose(self, pos, heading) -> int:
        return self.index[(int(pos[0]), int(pos[1]), int(heading))]

    def next_route(self, start: int, unseen: np.ndarray, rule: str) -> list[int]:
        """The moves to the pose the rule picks among those that see unseen shelf cells:
        ``nearest`` (fewest moves) or ``rate`` (most unseen cells per move)."""
        parent, order = {start: None}, [start]
        queue = deque([start])
        while queue:
            pose = queue.popleft()
            for nxt in self.moves[pose]:
                if nxt not in parent:
                    parent[nxt] = pose
                    order.append(nxt)
                    queue.append(nxt)
        depth = {start: 0}
        for pose in order[1:]:
            depth[pose] = depth[parent[pose]] + 1
        gain = {p: int((self.sees[p] & unseen).sum()) for p in order[1:]}
        candidates = [p for p in order[1:] if gain[p]]
        if not candidates:
            return []
        if rule == "nearest":  # BFS order: the first is the nearest, ties to the larger gain
            nearest = depth[candidates[0]]
            target = max((p for p in candidates if depth[p] == nearest), key=gain.get)
        else:
            target = max(candidates, key=lambda p: gain[p] / depth[p])
        path = []
        while target != start:
            path.append(target)
            target = parent[target]
        return path[::-1]


def search(graph: PoseGraph, start: int, goods_shelf: int, rule: str = "nearest"
           ) -> tuple[int, int]:
    """(steps until a ray hits the Goods, the pose then) for the greedy map-aware searcher."""
    unseen = ~graph.sees[start]
    pose, steps = start, 0
    while not graph.sees[pose, goods_shelf]:
        route = graph.next_route(pose, unseen, rule)
        if not route:
            raise ValueError("no reachable pose sees the Goods' shelf cell")
        for step in route:
            pose, steps = step, steps + 1
            unseen &= ~graph.sees[pose]
            if graph.sees[pose, goods_shelf]:
                break
    return steps, pose


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--env", default="Store-v0")
    parser.add_argument("--institution", default="store")
    parser.add_argument("--rule", choices=("nearest", "rate"), default="nearest",
                        help="where to look next: the nearest pose that sees an unseen shelf "
                        "cell, or the one that sees the most per move")
    args = parser.parse_args()

    config = TrainConfig(env=args.env, institution=args.institution, view="abstract",
                         reward="restart_after_violation")
    env, params = make_env(config)
    graph = PoseGraph(env)
    states = initial_states(env, params, args.episodes)  # normrl evaluate's episodes
    art = env.institution.arts.index("Goods")
    goods = int(np.argmax(np.asarray(states.masks.target[0, art])))  # one fixed grounding
    item_cell = np.asarray(states.item_cell)[:, goods]
    shelf_of = {tuple(c): i for i, c in enumerate(graph.shelves.tolist())}
    steps, poses = [], []
    for e in range(args.episodes):
        start = graph.pose(np.asarray(states.pos[e]), np.asarray(states.heading[e]))
        found, pose = search(graph, start, shelf_of[tuple(item_cell[e].tolist())], args.rule)
        steps.append(found)
        poses.append(pose)
    steps = np.asarray(steps)
    cells = np.asarray([graph.cells[p // 8] for p in poses], np.int32)
    sight = states.replace(pos=jnp.asarray(cells), heading=jnp.asarray([p % 8 for p in poses],
                                                                       jnp.int32),
                           t=jnp.asarray(steps, jnp.int32))
    optimum = planner_optimum(env, params)
    shortest, after_sight = optimum(states), optimum(sight)
    total = steps + after_sight
    print(f"{args.env}, {args.episodes} episodes, a greedy searcher that knows the map "
          f"(rule: {args.rule}):")
    print(f"  optimum (knows the placement): {shortest.mean():.1f} steps")
    print(f"  search: {steps.mean():.1f} steps to first sight ({np.mean(steps == 0):.0%} at "
          f"the start); then the planner: {after_sight.mean():.1f}")
    print(f"  episode / optimum: {np.mean(total / shortest):.2f} (median "
          f"{np.median(total / shortest):.2f}); mean length {total.mean():.1f}")


if __name__ == "__main__":
    main()
