"""The planners are exact: their length equals a brute-force breadth-first search, written
here, over the environment's own step, on 50 random episodes of the store and the market,
and on 13 of the same 50 draws in the factory yard, where the search is slowest (its clock
stays in the key). Those 13 are every draw whose optimum depends on the belt's phase (a
planner that keys the phase modulo ``belt_every`` instead of ``belt_every * SLOTS`` is longer
on draws 8 and 24; one that forgets the phase on 8, 11, 24, 26 and 31: each of the 50 was
checked), with short and long optima (16 to 52 steps) besides.

The search below shares no code with :mod:`normrl.envs.planning`: it expands every state of
a level with every action, drops states whose episode has ended without adherence, and
merges two states only when every leaf of the state is equal, except the leaves the
environment's state documents as feeding the observation alone (``motion``, ``executed``,
``last``) and, where nothing moves with time, the clock ``t``. It does not prune on final
violations. A planner that returned one step more than the optimum (for instance a leading
``wait``) fails every test here.

The market's planner bounds the market's optimum from below by the buyer's shortest
episode in the store alone. With the seller fixed (standing next to the register, taking
every payment in range) the market is a one-robot world the search can solve; the bound
must never exceed it, and must equal it whenever the buyer-alone plan, replayed in the
market with that seller, adheres.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from normrl.envs.registry import make

EPISODES = 50
# the factory yard's draws (of the EPISODES): see the module's docstring
FACTORY_EPISODES = (2, 8, 10, 11, 15, 18, 25, 26, 29, 30, 31, 34, 38)
CHUNK = 2048  # state-action pairs per call of the search's one compiled step
OBSERVATION_ONLY = ("motion", "executed", "last")


def key_without(*names):
    """A state batch's leaves except ``names`` (in the world's state, inside the norm
    wrapper's): states equal on them are merged."""
    def fields(state):
        return {f.name: fields(value) if f.name == "inner" and dataclasses.is_dataclass(value)
                else value
                for f in dataclasses.fields(state) if (value := getattr(state, f.name)) is not None
                and f.name not in names}

    def leaves(states):
        return jax.tree.leaves(fields(states))
    return leaves


def brute_force(env, params, key_leaves, seller=None):
    """``length(state, max_depth)``: the fewest steps from ``state`` to adherence (None past
    ``max_depth``). ``seller``: the fixed second action of a two-robot world."""
    actions = np.arange(env.num_actions)

    @jax.jit
    def expand(states, acts):
        def one(state, action):
            joint = action if seller is None else jnp.stack([action, seller])
            _, after, _, terminated, _, info = env.step(jax.random.key(0), state, joint, params)
            return after, jnp.all(info["adheres"]), jnp.any(terminated)
        return jax.vmap(one)(states, acts)

    def rows(states):
        leaves = [np.ascontiguousarray(x) for x in key_leaves(states)]
        n = leaves[0].shape[0]
        return np.concatenate([x.reshape(n, -1).view(np.uint8).reshape(n, -1) for x in leaves],
                              axis=1)

    def length(state, max_depth):
        level = jax.tree.map(lambda x: np.asarray(x)[None], state)
        seen = {rows(level)[0].tobytes()}
        for depth in range(1, max_depth + 1):
            n = jax.tree.leaves(level)[0].shape[0]
            parent, action = np.repeat(np.arange(n), len(actions)), np.tile(actions, n)
            children = []
            for lo in range(0, len(parent), CHUNK):
                real = min(CHUNK, len(parent) - lo)
                pick = np.resize(np.arange(lo, lo + real), CHUNK)  # padded: one compile
                after, adheres, ended = jax.device_get(
                    expand(jax.tree.map(lambda x: x[parent[pick]], level), action[pick]))
                if adheres[:real].any():
                    return depth
                live = np.flatnonzero(~ended[:real])
                children.append(jax.tree.map(lambda x: x[live], after))
            after = jax.tree.map(lambda *xs: np.concatenate(xs), *children)
            new = [i for i, row in enumerate(rows(after))
                   if (b := row.tobytes()) not in seen and not seen.add(b)]
            level = jax.tree.map(lambda x: x[np.asarray(new, dtype=np.int64)], after)
        return None

    return length


def starts(env, params, episodes=EPISODES, seed=0):
    keys = jax.random.split(jax.random.key(seed), episodes)
    return [env.jit_reset(k, params)[1] for k in keys]


def test_the_store_planner_is_as_short_as_brute_force():
    from normrl.envs.store.planner import shortest_plan

    env, params = make("Store3-v0", institution="store-basic", view="abstract")
    search = brute_force(env, params, key_without("t", *OBSERVATION_ONLY))
    for i, state in enumerate(starts(env, params)):
        planned = len(shortest_plan(env, params, state))
        assert search(state, planned) == planned, f"episode {i}"


def test_the_factory_yard_planner_is_as_short_as_brute_force():
    from normrl.envs.factory_yard.planner import shortest_plan

    env, params = make("FactoryYard-v0", view="abstract")
    # the belt moves with time: t stays in the key (states merge within a level only)
    search = brute_force(env, params, key_without(*OBSERVATION_ONLY))
    drawn = starts(env, params)
    for i in FACTORY_EPISODES:
        state = drawn[i]
        planned = len(shortest_plan(env, params, state))
        assert search(state, planned) == planned, f"episode {i}"


def seller_by_the_register(env, state):
    """``state`` with Kobby moved to a free cell next to the register (not Robby's)."""
    from normrl.envs.market.types import KOBBY, ROBBY
    from normrl.envs.store.generator import FREE

    register = np.asarray(env._fixed_cells[0])
    robby = np.asarray(state.pos[ROBBY])
    cells = [c for c in np.argwhere(np.asarray(env._base) == FREE)
             if np.abs(c - register).max() == 1 and not (c == robby).all()]
    return state.replace(pos=state.pos.at[KOBBY].set(jnp.asarray(cells[0], state.pos.dtype)))


def test_the_market_bound_is_the_optimum_with_the_seller_fixed():
    from normrl.envs.market.planner import buyer_alone_plan

    env, params = make("Market-v0", institution="market", view="abstract", items=3)
    receive = env.agent_action_names[1].index("ReceivePayment")
    search = brute_force(env, params, key_without("t", *OBSERVATION_ONLY), seller=receive)
    replay = jax.jit(lambda state, action: env.step(
        jax.random.key(0), state, jnp.stack([action, receive]), params))
    tight = 0
    for i, state in enumerate(starts(env, params)):
        state = seller_by_the_register(env, state)
        plan = buyer_alone_plan(env, state)
        adheres = False
        replayed = state
        for action in plan.actions:
            _, replayed, _, _, _, info = replay(replayed, action)
            adheres = bool(jnp.all(info["adheres"]))
        optimum = search(state, len(plan) + 6)
        assert optimum is not None and len(plan) <= optimum, f"episode {i}"
        if adheres:  # the bound is reached: nothing shorter may exist
            assert optimum == len(plan), f"episode {i}"
            tight += 1
    assert tight >= EPISODES // 2  # 15 of the first 20 when this test was written
