"""A lower bound on the market's episode length: the buyer's shortest adherent episode in
the store alone (same item placement, same start, store-basic norms), exactly, by the store's
planner.

    env, params = make_market(items=13)
    obs, state = env.reset(key, params)
    bound = buyer_alone_plan(env, state)        # len(bound) <= any adherent market episode

Every adherent market episode contains an adherent store-basic episode of Robby (the market
keeps the store's dynamics for Robby, the seller only adds constraints: a payment needs an
accept in the same step, and the seller can block a cell), so the store optimum bounds the
market's from below. The joint optimum over both robots' actions (64 joint actions a step)
is left out: its breadth-first search is 8² times wider.
"""

from __future__ import annotations

import jax
import numpy as np

from normrl.envs.market.env import MarketEnv
from normrl.envs.market.types import ROBBY, MarketState
from normrl.envs.planning import Plan
from normrl.envs.registry import make


def buyer_alone_plan(env: MarketEnv, state: MarketState, max_steps: int = 2000) -> Plan:
    """The store planner's optimum for Robby from this market state (an unbatched state)."""
    goods_row = env.institution.arts.index("Goods")
    goods = env.domain.objects[int(np.argmax(np.asarray(state.masks.target[goods_row])))]
    store, params = make("Store-v0", institution="store-basic", items=env.num_items,
                         view="abstract", goods=goods, max_steps=max_steps)
    _, start = store.jit_reset(jax.random.key(0), params)
    start = start.replace(pos=state.pos[ROBBY], heading=state.heading[ROBBY],
                          item_cell=state.item_cell, held=state.held)
    return store.plan(params, start)
