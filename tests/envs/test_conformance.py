"""One conformance test over every registered environment id: reset and step shapes, jit,
vmap, no recompilation across groundings, auto-reset, and a planner replay where the world
has a planner."""

from __future__ import annotations

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from normrl.envs.registry import REGISTRY, make

KEY = jax.random.key(0)
BATCH = 4
# a second Goods for each world (same shapes, another grounding: data, not code)
OTHER_GOODS = {"FactoryYard-v0": "box2"}


def _actions(env, n: int | None = None):
    agents = len(env.domain.agents)
    shape = ((n,) if n else ()) + ((agents,) if agents > 1 else ())
    return jnp.full(shape, env.action_names.index("wait"), jnp.int32)


@pytest.mark.parametrize("env_id", sorted(REGISTRY))
def test_conformance(env_id):
    env, params = make(env_id, max_steps=3)
    _, other = make(env_id, max_steps=3, goods=OTHER_GOODS.get(env_id, "drill"))
    agents, num_norms = len(env.domain.agents), env.monitor.num_norms
    obs_shape = (agents, env.observation_size) if agents > 1 else (env.observation_size,)

    def episode(keys, params):
        obs, state = jax.vmap(env.reset, (0, None))(keys, params)

        def body(state, key):
            out = jax.vmap(env.step_autoreset, (0, 0, 0, None))(
                jax.random.split(key, BATCH), state, _actions(env, BATCH), params)
            return out[1], (out[0], out[2], out[3], out[4], out[5])

        return obs, jax.lax.scan(body, state, jax.random.split(keys[0], 4))

    traced = jax.jit(chex.assert_max_traces(episode, n=1))
    chex.clear_trace_counter()
    keys = jax.random.split(KEY, BATCH)
    for p in (params, other):  # a new grounding: no second trace
        obs0, (state, (obs, reward, terminated, truncated, info)) = traced(keys, p)
    assert obs0.shape == (BATCH,) + obs_shape and obs.shape == (4, BATCH) + obs_shape
    assert reward.shape == (4, BATCH) + ((agents,) if agents > 1 else ())
    assert info["ns"].shape == (4, BATCH, num_norms) and info["ns"].dtype == jnp.int8
    assert info["final"].shape == (4, BATCH, num_norms) and info["cost"].shape == (4, BATCH)
    assert info["adheres"].dtype == jnp.bool_ and info["final_obs"].shape == obs.shape
    # waiting: truncated at the time limit (t = 3), then a fresh episode at t = 0
    assert np.asarray(truncated[2]).all() and not np.asarray(truncated)[[0, 1, 3]].any()
    assert not np.asarray(terminated).any() and (np.asarray(state.t) == 1).all()

    # the unbatched step has the same shapes
    _, s = env.jit_reset(KEY, params)
    out = env.jit_step(KEY, s, _actions(env), params)
    assert len(out) == 6 and out[0].shape == obs_shape

    if hasattr(getattr(env, "env", None), "shortest_plan"):
        params = make(env_id, institution="store-basic")[1]
        _, state = env.jit_reset(jax.random.key(1), params)
        plan = env.plan(params, state)
        for i, action in enumerate(plan.actions):
            _, state, _, terminated, _, info = env.jit_step(KEY, state, action, params)
            assert bool(info["adheres"]) == (i == len(plan) - 1)
        assert bool(terminated)
