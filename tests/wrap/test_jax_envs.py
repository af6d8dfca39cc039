"""The gymnax and Jumanji adapters on the real libraries, and the two worked examples
(``examples/catch``, ``examples/knapsack``): scripted episodes whose verdicts follow from the
institution, and a few PPO updates through ``normrl.train.train``."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import gymnax
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from normrl.functional.gymnax import from_gymnax
from normrl.semantics.reference import FULFILLED, NEUTRAL, VIOLATED
from normrl.train import TrainConfig, train

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
EPISODES = 64
TINY = TrainConfig(total_steps=2 * 8 * 16, num_envs=8, num_steps=16, minibatch_size=64,
                   epochs=1, hidden=(16,))


def example(name: str):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / name / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def player(env, params, policy, steps: int):
    """``play(how)``: scripted episodes from ``EPISODES`` keys, ``policy(inner state, how)``
    choosing the actions (``how`` is data: one compilation for every script); each episode's
    initial state, and its ``info`` at its last step (episodes that ended stay frozen)."""
    @jax.jit
    def run(keys, how):
        policy_of = lambda inner: policy(inner, how)
        _, first = jax.vmap(env.reset, (0, None))(keys, params)

        def body(carry, key):
            state, done, last = carry
            _, new, _, terminated, truncated, info = jax.vmap(env.step, (None, 0, 0, None))(
                key, state, jax.vmap(policy_of)(state.inner), params)
            keep = lambda a, b: jnp.where(done.reshape(done.shape + (1,) * (a.ndim - 1)), b, a)
            last = jax.tree.map(keep, dict(info, ended=terminated | truncated), last)
            return (jax.tree.map(keep, new, state), done | terminated | truncated, last), None

        start = jax.eval_shape(lambda s: jax.vmap(env.step, (None, 0, 0, None))(
            keys[0], s, jax.vmap(policy_of)(s.inner), params), first)
        blank = jax.tree.map(lambda x: jnp.zeros(x.shape, x.dtype),
                             dict(start[-1], ended=start[3]))
        (_, _, last), _ = jax.lax.scan(body, (first, jnp.zeros(EPISODES, bool), blank),
                                       jax.random.split(keys[0], steps))
        return first, last

    keys = jax.random.split(jax.random.key(7), EPISODES)
    return lambda how: run(keys, how)


def test_gymnax_time_limit_is_truncation_and_observations_are_flat():
    genv, gparams = gymnax.make("CartPole-v1")
    inner = from_gymnax(genv, gparams.replace(max_steps_in_episode=3))
    assert inner.observation_size == 4 and inner.num_actions == 2
    _, state = inner.reset(jax.random.key(0), inner.default_params)
    ends = []
    for _ in range(3):
        _, state, _, terminated, truncated, _ = inner.step(
            jax.random.key(1), state, 1, inner.default_params)
        ends.append((bool(terminated), bool(truncated)))
    assert ends == [(False, False), (False, False), (False, True)]
    catch = from_gymnax(*gymnax.make("Catch-bsuite"))
    assert catch.reset(jax.random.key(0), catch.default_params)[0].shape == (50,) == (
        catch.observation_size,)


# -- gymnax: Catch with the Patience institution -------------------------------------------
@pytest.fixture(scope="module")
def catch():
    module = example("catch")
    return module, *module.make_env()


def test_catch_patient_paddle_adheres_and_an_eager_one_only_when_the_ball_is_above_it(catch):
    module, env, params = catch

    def paddle(state, patient):  # toward the ball; a patient paddle waits for the lower half
        toward = jnp.sign(state.ball_x - state.paddle_x).astype(jnp.int32) + 1
        waits = patient & (state.ball_y < module.ROWS // 2)
        return jnp.where(waits, module.STAY, toward)

    play = player(env, params, paddle, module.ROWS)
    first, last = play(True)
    assert np.asarray(last["ended"]).all() and np.asarray(last["adheres"]).all()
    assert (np.asarray(last["ns"]) == FULFILLED).all()

    first, last = play(False)
    above = np.asarray(first.inner.ball_x == first.inner.paddle_x)
    assert 0 < above.sum() < EPISODES  # both kinds of episode occur among the keys
    np.testing.assert_array_equal(np.asarray(last["adheres"]), above)
    # moving early violates the first norm; the second still holds: it caught the ball
    np.testing.assert_array_equal(np.asarray(last["ns"])[:, 0],
                                  np.where(above, FULFILLED, VIOLATED))
    assert (np.asarray(last["ns"])[:, 1] == FULFILLED).all()


def test_catch_trains_with_normrl_ppo(catch):
    _, env, params = catch
    _, metrics = train(env, params, TINY, seeds=1)
    rates = np.asarray(metrics["adherence_rate"])
    assert rates.shape == (1, 2) and ((0 <= rates) & (rates <= 1)).all()
    assert np.asarray(metrics["episodes"]).sum() > 0  # Catch's episodes are 9 steps long


# -- Jumanji: Knapsack with the Consignment institution ------------------------------------
@pytest.fixture(scope="module")
def knapsack():
    module = example("knapsack")
    return module, *module.make_env()


def packing(inner, order):
    """Pack the first item of ``order`` (item indices, -1 past its end) that fits and is not
    packed yet; when none is left, pick its first item again, which closes the bag."""
    state, listed = inner[0], order >= 0
    free = listed & ~state.packed_items[order] & (state.weights[order] <= state.remaining_budget)
    return jnp.where(free.any(), order[jnp.argmax(free)], order[0]).astype(jnp.int32)


def orders(*items):
    return jnp.asarray(list(items) + [-1] * (6 - len(items)), jnp.int32)


def test_knapsack_verdicts_follow_the_reserved_and_priority_items(knapsack):
    module, env, params = knapsack
    play = player(env, params, packing, 2 * module.ITEMS)
    _, last = play(orders(0, 1, 2, 3, 4, 5))
    assert np.asarray(last["ended"]).all() and np.asarray(last["adheres"]).all()

    _, last = play(orders(6, 0, 1, 2))  # a reserved item first
    assert not np.asarray(last["adheres"]).any()
    assert (np.asarray(last["ns"])[:, 0] == VIOLATED).all()

    _, last = play(orders(2, 3, 4, 5))  # closed without a priority item
    assert np.asarray(last["ended"]).all() and not np.asarray(last["adheres"]).any()
    assert (np.asarray(last["ns"]) == [FULFILLED, NEUTRAL]).all()


def test_knapsack_trains_with_normrl_ppo(knapsack):
    _, env, params = knapsack
    _, metrics = train(env, params, TINY, seeds=1)
    rates = np.asarray(metrics["adherence_rate"])
    assert rates.shape == (1, 2) and ((0 <= rates) & (rates <= 1)).all()
    assert np.asarray(metrics["episodes"]).sum() > 0
