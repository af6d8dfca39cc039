"""Evaluate the policies :class:`~normrl.train.ippo.IPPO` trained: joint adherence, episode
length and each norm's violation rate over N seeded episodes, the agents acting with the
one-step shield over joint actions (:mod:`normrl.train.joint_shield`) or without it, since a
deployed team may or may not have it.

    result = evaluate_agents(trainer, params, episodes=100, shield=True)   # one trial's params
"""

from __future__ import annotations

from functools import partial
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from normrl.functional.shield import step_keys
from normrl.semantics.reference import VIOLATED
from normrl.train.evaluate import advance_episodes
from normrl.train.joint_shield import choose_joint, joint_masks, joint_shield


def evaluate_agents(trainer, params, episodes: int = 100, seed: int = 0, shield: bool = False,
                    greedy: bool = False, max_steps: int = 2000) -> dict[str, Any]:
    """Play ``episodes`` episodes with one trial's ``params`` (the agent axis leading, as
    :class:`~normrl.train.ippo.IPPO` holds them), sampled or ``greedy``; with ``shield`` every
    step's joint action is drawn through the shield, and ``shield_fallbacks`` counts the steps
    where it had to allow every joint action."""
    guard = None
    if shield:
        guard = trainer.shield or joint_shield(trainer.env, trainer.env_params, trainer.env_name)
    length, adheres, ns, fallbacks = _play(trainer, guard, episodes, max_steps, greedy, params,
                                           jax.random.PRNGKey(seed))
    length, adheres, ns = np.asarray(length), np.asarray(adheres), np.asarray(ns)
    return {"episodes": episodes, "shield": shield, "adherence_rate": float(adheres.mean()),
            "mean_length": float(length.mean()),
            "norm_violation_rate": [float(x) for x in (ns == VIOLATED).mean(axis=0)],
            "shield_fallbacks": int(fallbacks)}


@partial(jax.jit, static_argnums=(0, 1, 2, 3, 4))
def _play(trainer, guard, episodes: int, max_steps: int, greedy: bool, params, key):
    env, env_params = trainer.env, trainer.env_params
    reset_key, run_key = jax.random.split(key)
    obs, state = jax.vmap(env.reset, (0, None))(jax.random.split(reset_key, episodes),
                                                env_params)

    def play_step(carry, key):
        obs, state, done, length, adheres, ns, fallbacks = carry
        action_key, step_key = jax.random.split(key)
        keys = step_keys(step_key, episodes)
        logits = trainer._head("actor", params, trainer._inputs(obs))  # [A, E, actions]
        if guard is None:
            action = (jnp.argmax(logits, -1) if greedy
                      else jax.random.categorical(action_key, logits))
        else:
            allowed, fallback = joint_masks(guard, keys, state, env_params)
            action, _ = choose_joint(logits, allowed, action_key, greedy)
            fallbacks = fallbacks + (fallback & ~done).sum()
        new_obs, new_state, _, terminated, truncated, info = jax.vmap(
            env.step, (0, 0, 0, None))(keys, state, action.T, env_params)
        obs, state, done, length, ns, adheres = advance_episodes(
            (obs, state, done, length, ns, adheres), new_obs, new_state, terminated, truncated,
            info)
        return (obs, state, done, length, adheres, ns, fallbacks), None

    num_norms = trainer.ppo._num_norms((trainer.num_agents,))
    carry = (obs, state, jnp.zeros(episodes, bool), jnp.zeros(episodes, jnp.int32),
             jnp.zeros(episodes, bool), jnp.zeros((episodes, num_norms), jnp.int8),
             jnp.int32(0))
    (_, _, _, length, adheres, ns, fallbacks), _ = jax.lax.scan(
        play_step, carry, jax.random.split(run_key, max_steps))
    return length, adheres, ns, fallbacks
