"""The planner's plan, replayed in the environment, adheres in exactly its length."""

from __future__ import annotations

import jax
import pytest

from normrl.envs.registry import make
from normrl.envs.store.planner import shortest_plan


def replay(step, params, state, actions):
    """The step at which the replay first adheres (None if it never does)."""
    for i, action in enumerate(actions):
        _, state, reward, terminated, _, info = step(jax.random.key(0), state, action, params)
        if bool(info["adheres"]):
            assert bool(terminated) and float(reward) > 0.99
            return i + 1
    return None


@pytest.mark.parametrize("name,institution,view", [
    ("Store3-v0", "store-basic", "standard"), ("Store-v0", "store", "abstract")])
def test_plan_replays_to_adherence_in_its_length(name, institution, view):
    env, params = make(name, institution=institution, view=view)
    reset, step = env.jit_reset, env.jit_step
    for seed in (0, 1):
        _, state = reset(jax.random.key(seed), params)
        plan = shortest_plan(env, params, state)
        assert replay(step, params, state, plan.actions) == len(plan)
        # one step fewer never suffices: the plan is a shortest one
        assert replay(step, params, state, plan.actions[:-1]) is None
        acts = [env.action_names[a] for a in plan.actions if a >= 5]
        # GetGoods, Pay[, Exit]: each once, in the order the before-norms ask
        assert acts == list(env.action_names[5:5 + len(env.institution.acts)])


def test_plan_follows_a_regrounding():
    """Experiment 3 A: with Goods = drill the shortest plan picks the drill, not the battery."""
    env, params = make("Store3-v0", goods="drill")
    _, state = env.jit_reset(jax.random.key(0), params)
    plan = shortest_plan(env, params, state)
    for action in plan.actions:
        _, state, *_ = env.jit_step(jax.random.key(0), state, action, params)
    assert int(state.held) == env.domain.objects.index("drill")
