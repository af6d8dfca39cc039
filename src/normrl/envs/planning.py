"""Exact shortest adherent action sequences by breadth-first search over the env's own step.

The search expands every state of a level with every action through the jitted, vmapped
``env.step``, so the plan follows exactly the dynamics and the monitor the agent sees. States
are merged by a key the environment chooses (its world state plus the monitor's summaries,
and the phase of anything that moves with time); a state with a final violation is dropped,
since no continuation of it can adhere. The first level holding an adherent state gives the
optimum. Each environment's ``planner.py`` supplies its key.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from normrl.semantics.reference import VIOLATED

CHUNK = 256  # states expanded per jitted call; one compile serves every level and params


@dataclass(frozen=True)
class Plan:
    actions: tuple[int, ...]  # the env's action indices, in order
    expanded: int  # states expanded
    seconds: float

    def __len__(self) -> int:
        return len(self.actions)


def _expander(env):
    actions = jnp.arange(env.num_actions)

    def expand(states, params):
        def one(state):
            return jax.vmap(lambda a: env.step(jax.random.key(0), state, a, params))(actions)

        _, nxt, _, terminated, _, info = jax.vmap(one)(states)
        dead = jnp.any((info["ns"] == VIOLATED) & info["final"], axis=-1) | (terminated
                                                                        & ~info["adheres"])
        return nxt, info["adheres"], dead

    return jax.jit(expand)


_CACHE: dict[int, Any] = {}


def bfs(env, params, state, key_fn: Callable[[Any], np.ndarray], max_depth: int = 2000) -> Plan:
    """The shortest action sequence from ``state`` to an adherent prefix.

    ``key_fn`` maps a batch of states (numpy leaves, leading axis n) to int64[n, k] rows that
    are equal exactly when two states have the same future.
    """
    start = time.perf_counter()
    cache_key = id(env)
    if cache_key not in _CACHE:
        _CACHE[cache_key] = (env, _expander(env))  # holding env keeps its id unique
    expand = _CACHE[cache_key][1]
    num_actions = env.num_actions
    frontier = jax.tree_util.tree_map(lambda x: np.asarray(x)[None], state)
    visited = {key_fn(frontier)[0].tobytes()}
    levels: list[tuple[np.ndarray, np.ndarray]] = []  # per level: parent index, action
    expanded = 0
    for _ in range(max_depth):
        size = jax.tree_util.tree_leaves(frontier)[0].shape[0]
        if size == 0:
            break
        new_states, parents, acts = [], [], []
        for lo in range(0, size, CHUNK):
            idx = np.arange(lo, min(lo + CHUNK, size))
            padded = np.concatenate([idx, np.full(CHUNK - len(idx), idx[0])])
            nxt, adheres, dead = jax.device_get(expand(_take(frontier, padded), params))
            expanded += len(idx)
            flat = _flatten(nxt, len(idx))
            adheres = adheres[: len(idx)].reshape(-1)
            dead = dead[: len(idx)].reshape(-1)
            parent = np.repeat(idx, num_actions)
            action = np.tile(np.arange(num_actions), len(idx))
            if adheres.any():
                j = int(np.argmax(adheres))
                plan = [int(action[j])]
                p = int(parent[j])
                for level_parent, level_action in reversed(levels):
                    plan.append(int(level_action[p]))
                    p = int(level_parent[p])
                return Plan(tuple(reversed(plan)), expanded, time.perf_counter() - start)
            keys = key_fn(flat)
            keep = []
            for j in np.flatnonzero(~dead):
                k = keys[j].tobytes()
                if k not in visited:
                    visited.add(k)
                    keep.append(j)
            keep_idx = np.asarray(keep, dtype=np.int64)
            new_states.append(_take(flat, keep_idx))
            parents.append(parent[keep_idx])
            acts.append(action[keep_idx])
        frontier = jax.tree_util.tree_map(lambda *xs: np.concatenate(xs), *new_states)
        levels.append((np.concatenate(parents), np.concatenate(acts)))
    raise RuntimeError("no adherent action sequence exists from this state")


def _take(tree, index: np.ndarray):
    return jax.tree_util.tree_map(lambda x: x[index], tree)


def _flatten(tree, n: int):
    """[chunk, actions, ...] leaves -> [n * actions, ...], dropping the padding."""
    return jax.tree_util.tree_map(lambda x: x[:n].reshape((n * x.shape[1],) + x.shape[2:]), tree)


def leaves_key(*leaves: np.ndarray) -> np.ndarray:
    """int64[n, k]: the given per-state arrays (leading axis n) flattened side by side."""
    return np.concatenate([np.asarray(x).reshape(x.shape[0], -1).astype(np.int64)
                           for x in leaves], axis=1)
