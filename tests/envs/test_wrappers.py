"""FrameStackObservation: the last N frames of the wrapped env, and everything else its;
EgocentricObservation: the wrapped env's observation without the absolute heading."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from normrl.functional.base import batch_step_autoreset
from normrl.envs.registry import make
from normrl.envs.wrappers import EgocentricObservation, FrameStackObservation
from normrl.train.config import TrainConfig
from normrl.train.evaluate import evaluate, initial_states, network_policy, planner_optimum
from normrl.train.run import make_env


def test_observations_are_the_last_frames_oldest_first():
    env, params = make("Store3-v0", view="abstract")
    stacked = FrameStackObservation(env, 3)
    key = jax.random.key(0)
    obs, state = stacked.reset(key, params)
    first, inner = env.reset(key, params)
    assert stacked.observation_size == 3 * env.observation_size == obs.shape[-1]
    np.testing.assert_array_equal(obs, jnp.tile(first, 3))  # a new episode repeats frame 0
    frames = [first]
    for t, action in enumerate([0, 2, 1, 0]):
        step_key = jax.random.key(t + 1)
        obs, state, reward, *_ = stacked.step(step_key, state, action, params)
        inner_obs, inner, inner_reward, *_ = env.step(step_key, inner, action, params)
        frames.append(inner_obs)
        np.testing.assert_array_equal(obs, jnp.concatenate(([first] * 3 + frames)[-3:]))
        assert reward == inner_reward
    assert stacked.unwrapped is env and stacked.unwrapped_state(state) is state.inner
    assert stacked.num_actions == env.num_actions and stacked.institution is env.institution


def test_autoreset_starts_a_fresh_stack_and_agents_stack_their_own():
    env, params = make("Market-v0", view="abstract")
    stacked = FrameStackObservation(env, 2)
    keys = jax.random.split(jax.random.key(1), 4)
    # jitted: one program each (run op by op, the two took some 700 compilations)
    obs, states = jax.jit(jax.vmap(stacked.reset, (0, None)))(keys, params)
    assert obs.shape == (4, env.num_agents, 2 * env.observation_size)
    # end every episode at once: a state at the time limit truncates on its next step
    inner = states.inner
    ended = states._replace(inner=inner.replace(t=jnp.full_like(inner.t, 10**6)))
    actions = jnp.zeros((4, env.num_agents), jnp.int32)
    step = jax.jit(lambda key, states, actions, params: batch_step_autoreset(
        stacked, key, states, actions, params))
    new_obs, new_states, *_ , info = step(jax.random.key(2), ended, actions, params)
    half = env.observation_size
    np.testing.assert_array_equal(new_obs[..., :half], new_obs[..., half:])
    assert not np.array_equal(np.asarray(info["final_obs"][..., :half]),
                              np.asarray(info["final_obs"][..., half:]))


def test_a_stacked_run_evaluates_with_the_planner_and_records_its_stack():
    config = dataclasses.replace(TrainConfig(env="Store3-v0", institution="store-basic"),
                                 frame_stack=2)
    env, params = make_env(config)
    assert isinstance(env, FrameStackObservation)
    assert TrainConfig.from_json(config.to_json()).frame_stack == 2
    optimum = planner_optimum(env, params)
    states = jax.jit(lambda params: initial_states(env, params, 2))(params)  # one program
    assert (optimum(states) > 0).all()  # planned on the inner env's states
    from normrl.train.networks import init_actor_critic

    network = init_actor_critic(jax.random.key(0), env.observation_size, env.num_actions, (8,))
    result = evaluate(env, params, network_policy(network), 2, optimum=optimum, max_steps=20)
    assert result.episodes == 2 and result.mean_optimal_length > 0


def test_stack_must_be_positive():
    env, _ = make("Store3-v0")
    with pytest.raises(ValueError, match="at least 1"):
        FrameStackObservation(env, 0)


def test_egocentric_observations_hide_the_heading_and_turn_the_move_into_the_agents_frame():
    from normrl.envs.store.types import BACKWARD, FORWARD

    env, params = make("Store-v0", view="abstract", institution="store")
    own = EgocentricObservation(env)
    at = own.heading_at
    key = jax.random.key(3)
    obs, state = own.reset(key, params)
    inner_obs, inner = env.reset(key, params)
    assert own.observation_size == env.observation_size and at == 7 * (3 + 4)
    moves = {FORWARD: 1.0, BACKWARD: -1.0}
    seen = set()
    for heading in range(8):  # every heading, straight and diagonal
        placed = inner.replace(heading=jnp.int32(heading), pos=jnp.asarray([6, 3], jnp.int32))
        for action, forward in moves.items():
            obs, _, *_ = own.step(key, state._replace(inner=placed), action, params)
            inner_obs, moved, *_ = env.step(key, placed, action, params)
            if not (np.asarray(moved.motion) != 0).any():
                continue  # blocked: no move to turn
            seen.add(heading)
            np.testing.assert_allclose(obs[at:at + 4], [0, 0, forward * np.hypot(
                *np.asarray(moved.motion)), 0], atol=1e-6)
            rest = np.r_[0:at, at + 4:env.observation_size]
            np.testing.assert_array_equal(obs[rest], inner_obs[rest])
            assert np.abs(inner_obs[at:at + 2]).sum() > 0  # the store itself shows the heading
    assert seen == set(range(8))


def test_an_egocentric_run_records_it_and_its_checkpoint_evaluates_elsewhere_the_same_way():
    config = dataclasses.replace(TrainConfig(env="Store-v0", institution="store-basic",
                                             view="abstract"), egocentric=True)
    env, _ = make_env(config)
    assert isinstance(env, EgocentricObservation)
    assert TrainConfig.from_json(config.to_json()).egocentric
    yard, _ = make_env(dataclasses.replace(config, env="FactoryYard-v0"))
    assert isinstance(yard, EgocentricObservation) and yard.heading_at == env.heading_at
