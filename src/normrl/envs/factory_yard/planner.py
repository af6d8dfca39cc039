"""Shortest adherent episodes in the factory yard, exactly: BFS over cell, heading, fork,
busy flag, the belt's phase and lifted boxes, and norm progress.

The belt moves with time, so the key carries the phase ``t mod (belt_every · SLOTS)``: two
states merge only when the belt will look the same from then on.
"""

from __future__ import annotations

import jax
import numpy as np

from normrl.envs.factory_yard.types import SLOTS
from normrl.envs.planning import Plan, bfs, leaves_key
from normrl.functional.core import NormEnv, NormParams, NormState


def shortest_plan(env: NormEnv, params: NormParams, state: NormState) -> Plan:
    period = int(params.belt_every) * SLOTS

    def key(states: NormState) -> np.ndarray:
        summaries = jax.tree_util.tree_leaves((states.monitor.summaries, states.carry))
        return leaves_key(states.pos, states.heading, states.held, states.busy,
                          np.asarray(states.t) % period, states.lifted, states.gate_open,
                          *summaries)

    return bfs(env, params, state, key, max_depth=int(params.max_steps))
