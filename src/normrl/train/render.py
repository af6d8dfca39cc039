"""A trained policy as the observation -> action function the viewer plays
(:func:`normrl.envs.recording.record_gif`)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from normrl.train.networks import actor_critic


def greedy_policy(policy_params: dict):
    """``obs -> action``: the network's most likely action."""
    act = jax.jit(lambda obs: jnp.argmax(actor_critic(policy_params, obs)[0]))
    return lambda obs: int(act(np.asarray(obs)))


def record_policy_gif(env, env_params, policy_params, path, *, seed: int = 0,
                      max_steps: int = 300, fps: float = 8.0) -> dict:
    from normrl.envs.recording import record_gif

    return record_gif(env, env_params, str(path), seed=seed, policy=greedy_policy(policy_params),
                      max_steps=max_steps, fps=fps)
