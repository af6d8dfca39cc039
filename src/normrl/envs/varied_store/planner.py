"""Shortest adherent episodes in the varied store, exactly: the store's search
(:mod:`normrl.envs.store.planner`) with the variations in the state key (and the time, since
absent and riding items change with it)."""

from __future__ import annotations

import jax
import numpy as np

from normrl.envs.planning import Plan, bfs, leaves_key
from normrl.functional.core import NormEnv, NormParams, NormState


def varied_key(states: NormState) -> np.ndarray:
    summaries = jax.tree_util.tree_leaves((states.monitor.summaries, states.carry))
    return leaves_key(states.pos, states.heading, states.held, states.item_cell,
                      states.door_open, states.busy, states.gone, states.appear, states.t,
                      *summaries)


def shortest_plan(env: NormEnv, params: NormParams, state: NormState) -> Plan:
    """The exact shortest adherent action sequence from ``state`` (unbatched, wrapped)."""
    return bfs(env, params, state, varied_key, max_depth=int(params.max_steps))
