"""How short can a store episode be, at best, for a robot that does not know the placement?

The planner's optimum, which ``normrl evaluate`` divides episode lengths by, knows which shelf
cell holds the Goods. A robot does not: it learns it from its observation. This script
computes, for every start pose, the exact best expected ratio ``length / optimum`` of a robot
that knows the map and is told more than the store's observation tells: the contents of every
shelf cell its rays hit (as the observation does) and of every shelf cell within the ``near``
radius of its cell (the observation gives only one bit, "the Goods is within 2 cells").
More information can only help, so no policy of the store's observation, with memory or
without, that adheres in every episode, can do better on average than this bound.

Why a route: before the robot learns where the Goods is, all it has learnt is which cells do
not hold it. The placement is a uniform random injection of the items into the shelf cells,
so the Goods is then equally likely on every cell not yet discovered, and what the robot does
next depends on nothing else: the best searcher follows one fixed route until it discovers
the Goods, then the planner. The best route is found by A* over (pose, undiscovered cells),
every step charging each undiscovered cell one step of latency, with the informed cost from
the current pose as a consistent heuristic.

    python scripts/analysis/search_bound.py     # every start pose, about 40 min on one core
    python scripts/analysis/search_bound.py --discover rays --starts 20
        # rays only: the best route of a robot that ignores near (achievable)
"""

from __future__ import annotations

import argparse
import heapq
import sys
from collections import deque
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from map_aware_search import PoseGraph

from normrl.envs.store.types import DIRECTIONS
from normrl.train.config import TrainConfig
from normrl.train.run import make_env


def pose_distances(moves: list[list[int]]) -> np.ndarray:
    """int[P, P]: the fewest moves from pose to pose (BFS from each)."""
    count = len(moves)
    dist = np.full((count, count), np.iinfo(np.int32).max, np.int64)
    for source in range(count):
        row = dist[source]
        row[source] = 0
        queue = deque([source])
        while queue:
            pose = queue.popleft()
            for nxt in moves[pose]:
                if row[nxt] > row[pose] + 1:
                    row[nxt] = row[pose] + 1
                    queue.append(nxt)
    return dist


def informed_costs(env, graph: PoseGraph, dist: np.ndarray) -> np.ndarray:
    """int[P, S]: the shortest adherent rest of an episode from a pose, empty-handed and with
    no norm settled, when the Goods stands on shelf cell s. Moves to a pose facing the
    Goods, pick; to a pose next to the register, pay; to a pose facing the door, exit. Equal
    to the planner's optimum (tested), and much faster for every pose at once."""
    cells = graph.pose_cells
    front = cells + np.asarray(DIRECTIONS)[np.tile(np.arange(8), len(graph.cells))]
    register = np.asarray(env.layout.fixed["R"])
    door = np.asarray(env.layout.fixed["D"])
    pay = np.flatnonzero(np.abs(cells - register).max(axis=1) <= 1)
    leave = np.flatnonzero((front == door).all(axis=1))
    after_pay = dist[:, leave].min(axis=1) + 1
    holding = (dist[:, pay] + after_pay[pay]).min(axis=1) + 1
    costs = np.zeros((len(cells), len(graph.shelves)), np.int64)
    for shelf, cell in enumerate(graph.shelves):
        picks = np.flatnonzero((front == cell).all(axis=1))
        costs[:, shelf] = (dist[:, picks] + holding[picks]).min(axis=1) + 1
    return costs


def discovery(graph: PoseGraph, radius: int | None) -> np.ndarray:
    """bool[P, S]: shelf cells whose contents a pose reveals: those its rays hit, and, with
    ``radius``, every one within that Chebyshev distance of its cell."""
    if radius is None:
        return graph.sees.copy()
    near = np.abs(graph.pose_cells[:, None, :] - graph.shelves[None]).max(axis=-1) <= radius
    return graph.sees | near


def best_route(moves, discovers: np.ndarray, costs: np.ndarray, start: int,
               weights: np.ndarray, budget: int = 5_000_000) -> tuple[float, bool]:
    """(min over routes of sum_s weights[s] * (steps until s is discovered + costs[pose then, s]),
    exact). The Goods' cell s is uniform, so this over the number of cells is the best
    expected cost. Past ``budget`` expansions the smallest f on the open list is returned, a
    lower bound (the heuristic is consistent), with ``exact`` False."""
    if costs.shape[1] > 62:
        raise ValueError(f"{costs.shape[1]} shelf cells: the bitmask of hidden cells holds 62")
    bits = np.int64(1) << np.arange(costs.shape[1], dtype=np.int64)  # hidden cells as a bitmask
    weighted = weights * costs  # [P, S]
    hidden = ~discovers[start]
    spent = float(weighted[start][~hidden].sum())
    key = int(bits[hidden].sum())
    best = {(start, key): spent}
    frontier = [(spent + float(weighted[start][hidden].sum()), spent, start, key)]
    successors = [np.asarray(m) for m in moves]
    for _ in range(budget):
        _, spent, pose, key = heapq.heappop(frontier)
        if best[(pose, key)] < spent:
            continue
        if key == 0:
            return spent, True
        hidden = (key & bits) != 0
        nxt = successors[pose]
        found, still = hidden & discovers[nxt], hidden & ~discovers[nxt]
        # every hidden cell waits one more step; a cell found now pays the rest from there
        cost = spent + float(weights[hidden].sum()) + (weighted[nxt] * found).sum(axis=1)
        rest = (weighted[nxt] * still).sum(axis=1)
        keys = (still * bits).sum(axis=1)
        for pose_j, key_j, cost_j, rest_j in zip(nxt.tolist(), keys.tolist(), cost.tolist(),
                                                 rest.tolist()):
            if cost_j < best.get((pose_j, key_j), np.inf) - 1e-9:
                best[(pose_j, key_j)] = cost_j
                heapq.heappush(frontier, (cost_j + rest_j, cost_j, pose_j, key_j))
    return frontier[0][0], False


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--env", default="Store-v0")
    parser.add_argument("--institution", default="store")
    parser.add_argument("--discover", choices=("rays+near", "rays"), default="rays+near",
                        help="what a pose reveals: the cells its rays hit and all within the "
                        "near radius (a lower bound), or only those its rays hit")
    parser.add_argument("--starts", type=int, default=0,
                        help="start poses drawn at random (0: every pose, the exact mean)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--budget", type=int, default=5_000_000,
                        help="A* expansions per start and target before it stops at a bound")
    args = parser.parse_args()

    config = TrainConfig(env=args.env, institution=args.institution, view="abstract",
                         reward="restart_after_violation")
    env, params = make_env(config)
    graph = PoseGraph(env)
    costs = informed_costs(env, graph, pose_distances(graph.moves))
    radius = int(params.near_radius) if args.discover == "rays+near" else None
    discovers = discovery(graph, radius)
    poses = np.arange(len(costs))
    if args.starts:
        poses = np.random.default_rng(args.seed).choice(poses, args.starts, replace=False)
    ratio, length, exact = [], [], True
    for done, start in enumerate(poses.tolist(), 1):
        r, exact_r = best_route(graph.moves, discovers, costs, start, 1.0 / costs[start],
                                args.budget)
        n, exact_n = best_route(graph.moves, discovers, costs, start,
                                np.ones(costs.shape[1]), args.budget)
        ratio.append(r / costs.shape[1])
        length.append(n / costs.shape[1])
        exact &= exact_r and exact_n
        print(f"\r{done}/{len(poses)} start poses", end="", file=sys.stderr, flush=True)
    print(file=sys.stderr)
    ratio, length = np.asarray(ratio), np.asarray(length)
    informed = costs[poses].mean()
    which = "every start pose" if not args.starts else f"{args.starts} random start poses"
    print(f"{args.env}, {which}, a robot told the contents of the shelf cells its "
          f"{'rays hit and those within ' + str(radius) + ' cells' if radius else 'rays hit'}"
          f"{'' if exact else ' (some searches stopped at a bound: the figures are bounds)'}:")
    print(f"  mean of length / optimum, best route: {ratio.mean():.3f} "
          f"(per start pose {ratio.min():.3f}-{ratio.max():.3f})")
    print(f"  mean length, best route: {length.mean():.2f} steps; mean optimum (knows the "
          f"placement): {informed:.2f}; ratio of means {length.mean() / informed:.3f}")


if __name__ == "__main__":
    main()
