"""The one-step shield on wrapped functional environments: its mask is the monitor's verdict on
each action, a policy that uses it commits no violation it can prevent (and the same policy
without it does), and where every action violates it allows all and says so."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import normrl
from normrl.functional.base import batch_step_autoreset
from normrl.functional import Shield, Shielded, ShieldError
from normrl.functional.shield import new_violations, step_keys
from normrl.train.masking import masked_logits
from tests.corridor import DOMAIN, GROUNDING, INSTITUTION, LENGTH, PAY, TAKE, Corridor, labels
from tests.wrap.shield_worlds import GATE, RIGHT, STAY, turnstile, two_walkers

KEY = jax.random.key(0)
ENVS, STEPS = 64, 40


def corridor():
    return normrl.wrap(Corridor(), INSTITUTION, DOMAIN, GROUNDING, labeling=labels)


def rollout(env, params, key=KEY, steps=STEPS):
    """A uniform random policy on ENVS environments for ``steps`` steps with auto-reset, masked
    by the shield where ``shielded``: the violations committed per norm and the fallback count."""
    shield = Shield(env)
    _, states = env.jit_batch_reset(jax.random.split(key, ENVS), params)

    @jax.jit
    def run(shielded):
        def body(carry, key):
            states, committed, fallbacks = carry
            action_key, step_key = jax.random.split(key)
            mask, fallback = jax.vmap(shield.mask, (0, 0, None))(step_keys(step_key, ENVS),
                                                                 states, params)
            mask = mask | ~shielded
            actions = jax.random.categorical(
                action_key, masked_logits(jnp.zeros((ENVS, env.num_actions)), mask))
            _, nxt, _, _, _, info = batch_step_autoreset(env, step_key, states, actions, params)
            committed = committed + new_violations(states.ns, info["ns"]).sum(0)
            return (nxt, committed, fallbacks + (fallback & shielded).sum()), None

        init = (states, jnp.zeros(env.num_norms, jnp.int32), jnp.int32(0))
        return jax.lax.scan(body, init, jax.random.split(key, steps))[0][1:]

    return [tuple(map(np.asarray, run(jnp.bool_(s)))) for s in (False, True)]


def test_the_mask_is_the_monitors_verdict_on_each_action():
    env = corridor()
    params = env.make_params()
    shield = Shield(env)

    @jax.jit
    def check(key):
        """States reached by random actions; per state the mask and each action's outcome."""
        _, states = jax.vmap(env.reset, (0, None))(jax.random.split(key, ENVS), params)

        def body(states, key):
            mask, fallback = jax.vmap(shield.mask, (0, 0, None))(step_keys(key, ENVS), states,
                                                                 params)

            def outcome(state, step_key):
                info = jax.vmap(lambda a: env.step(step_key, state, a, params)[5])(
                    jnp.arange(env.num_actions))
                return jnp.any(new_violations(state.ns, info["ns"]), -1)

            violates = jax.vmap(outcome)(states, step_keys(key, ENVS))
            actions = jax.random.randint(key, (ENVS,), 0, env.num_actions)
            states = batch_step_autoreset(env, key, states, actions, params)[1]
            return states, (mask, fallback, violates)

        return jax.lax.scan(body, states, jax.random.split(key, 12))[1]

    mask, fallback, violates = map(np.asarray, check(KEY))
    np.testing.assert_array_equal(mask, ~violates | fallback[..., None])
    assert violates.any() and not fallback.any()


def test_paying_before_taking_is_masked_and_allowed_after():
    env = corridor()
    params = env.make_params()
    mask_of = jax.jit(Shield(env).mask)
    _, state = env.reset(KEY, params)
    mask, _ = mask_of(KEY, state, params)
    assert np.asarray(mask).tolist() == [True, True, True, False]  # pay first: before() is v
    for action in [0] * LENGTH + [TAKE]:
        state = env.jit_step(KEY, state, jnp.int32(action), params)[1]
    mask, _ = mask_of(KEY, state, params)
    assert bool(mask[PAY])


def test_a_shielded_policy_commits_no_violation_and_the_same_policy_unshielded_does():
    env = corridor()
    params = env.make_params()
    (unshielded, _), (shielded, fallbacks) = rollout(env, params)
    assert unshielded.sum() > 10  # the same random policy violates without the shield ...
    assert shielded.sum() == 0 and fallbacks == 0  # ... and never with it


def test_a_violation_only_a_longer_look_ahead_avoids_is_allowed_counted_and_reported():
    env = turnstile()
    params = env.make_params()
    shield = Shield(env)
    mask_of = jax.jit(shield.mask)
    _, state = env.reset(KEY, params)
    for _ in range(GATE - 1):  # onto the turnstile without the goods: no violation yet
        mask, fallback = mask_of(KEY, state, params)
        assert bool(mask[RIGHT]) and not bool(fallback)
        state = env.jit_step(KEY, state, jnp.int32(RIGHT), params)[1]
    assert int(state.x) == GATE
    mask, fallback = mask_of(KEY, state, params)  # every action lets the walker out
    assert bool(fallback) and bool(jnp.all(mask))

    wrapped = Shielded(env)
    _, s = wrapped.jit_reset(KEY, params)
    for _ in range(GATE - 1):
        _, s, *_, info = wrapped.jit_step(KEY, s, jnp.int32(RIGHT), params)
    assert bool(info["shield_fallback"]) and int(s.fallbacks) == 1
    *_, info = wrapped.jit_step(KEY, s, jnp.int32(STAY), params)
    assert int(info["cost"]) == 1  # it cannot be prevented one step ahead
    assert np.asarray(info["cost_vector"]).tolist() == [1]


def test_shielded_puts_the_mask_in_info_and_the_observation_through_autoreset():
    env, walkers = Shielded(corridor(), observe=True), 32
    params = env.default_params()
    obs, states = env.jit_batch_reset(jax.random.split(KEY, walkers), params)
    assert obs.shape == (walkers, env.observation_size) == (walkers, Corridor.observation_size + 4)
    np.testing.assert_array_equal(np.asarray(obs[:, -4:]), np.tile([1, 1, 1, 0], (walkers, 1)))
    plain, _ = corridor().jit_batch_reset(jax.random.split(KEY, walkers), params)
    np.testing.assert_array_equal(np.asarray(obs[:, :-4]), np.asarray(plain))  # same episodes
    for t in range(22):  # past the 20-step limit: the episodes restart
        obs, states, *_, info = env.jit_batch_step(jax.random.key(t), states,
                                                   jnp.full(walkers, TAKE), params)
    assert (np.asarray(states.inner.t) == 2).all()
    np.testing.assert_array_equal(np.asarray(obs[:, -4:], bool), np.asarray(states.action_mask))
    # the new episode's mask: pay only for the walkers that took the goods in it
    held = np.asarray(states.inner.held) > 0
    assert held.any() and not held.all()
    np.testing.assert_array_equal(np.asarray(obs[:, -1], bool), held)
    assert info["action_mask"].shape == (walkers, 4)


def test_agent_masks_and_joint_masks_of_two_walkers():
    env = two_walkers()
    params = env.make_params()
    shield = Shield(env)
    _, state = env.reset(jax.random.key(3), params)
    masks, fallback = jax.jit(shield.agent_masks)(KEY, state, jnp.zeros(2, jnp.int32), params)
    assert masks.shape == (2, 4) and not bool(jnp.any(fallback))
    assert not bool(jnp.any(masks[:, PAY]))  # neither has taken the goods
    joint, _ = jax.jit(shield.joint_mask)(KEY, state, params)
    assert joint.shape == (4, 4)
    # the walkers do not interact, so a joint action is safe iff each agent's action is
    np.testing.assert_array_equal(np.asarray(joint),
                                  np.asarray(masks[0][:, None] & masks[1][None, :]))
    with pytest.raises(ShieldError, match="2 agents; use agent_masks"):
        shield.mask(KEY, state, params)


def test_an_environment_that_cannot_be_simulated_is_named():
    class Opaque:
        num_actions = 4

        def step(self, action):
            return None

    with pytest.raises(ShieldError, match="cannot shield Opaque.*needs functional reset.*"
                                          "predict\\(obs, action, info, env\\)"):
        Shield(Opaque())


def test_the_shield_of_a_normrl_world_is_its_monitors_verdict():
    from normrl.envs.registry import make

    env, params = make("Store3-v0", institution="store", view="abstract", reward="adherence")
    shield = Shield(env, params)

    @jax.jit
    def check(key):
        _, states = jax.vmap(env.reset, (0, None))(jax.random.split(key, 16), params)

        def body(states, key):
            mask, fallback = jax.vmap(shield.mask, (0, 0, None))(step_keys(key, 16), states,
                                                                 params)
            infos = jax.vmap(lambda s: jax.vmap(lambda a: env.step(key, s, a, params)[5])(
                jnp.arange(env.num_actions)))(states)
            violates = jnp.any(new_violations(states.ns[:, None], infos["ns"]), -1)
            actions = jax.random.randint(key, (16,), 0, env.num_actions)
            return batch_step_autoreset(env, key, states, actions, params)[1], \
                (mask, fallback, violates)

        return jax.lax.scan(body, states, jax.random.split(key, 100))[1]

    mask, fallback, violates = map(np.asarray, check(KEY))
    np.testing.assert_array_equal(mask, ~violates | fallback[..., None])
    assert violates.any()


def test_on_exp4s_store_a_random_policy_violates_alone_and_never_through_the_shield():
    """Store-v0 with the 5-norm institution (Experiment 4's): the one-step-preventable norms."""
    from normrl.envs.registry import make

    env, params = make("Store-v0", institution="store", view="abstract", reward="adherence")
    (unshielded, _), (shielded, fallbacks) = rollout(env, params, steps=300)
    norms = [str(n) for n in env.institution.norms]
    committed = {norm for norm, count in zip(norms, unshielded) if count}
    assert committed == {norms[0], norms[2], norms[4]}, committed  # mustUse and both before()
    assert shielded.sum() == 0 and fallbacks == 0
