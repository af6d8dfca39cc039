"""Shortest adherent episodes in the store, exactly (BFS over cell, heading, held item and
norm progress).

    env, params = normrl.envs.make("Store-v0", institution="store")
    obs, state = env.reset(key, params)
    plan = shortest_plan(env, params, state)     # plan.actions, len(plan)

The search runs the env's own jitted step (:mod:`normrl.envs.planning`), so replaying
``plan.actions`` from ``state`` reaches adherence in exactly ``len(plan)`` steps. It works for
either view and for any institution the store is grounded with. Evaluation reports episode
length divided by this optimum.
"""

from __future__ import annotations

import jax
import numpy as np

from normrl.envs.planning import Plan, bfs, leaves_key
from normrl.functional.core import NormEnv, NormParams, NormState


def store_key(states: NormState) -> np.ndarray:
    # motion, executed and last only feed the observation, t only the time limit: a state's
    # future depends on the rest
    summaries = jax.tree_util.tree_leaves((states.monitor.summaries, states.carry))
    return leaves_key(states.pos, states.heading, states.held, states.item_cell,
                      states.door_open, *summaries)


def shortest_plan(env: NormEnv, params: NormParams, state: NormState) -> Plan:
    """The exact shortest adherent action sequence from ``state`` (an unbatched state of the
    wrapped store, ``normrl.make``'s)."""
    return bfs(env, params, state, store_key, max_depth=int(params.max_steps))
