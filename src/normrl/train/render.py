"""A trained policy as the observation -> action function the viewer plays
(:func:`normrl.envs.recording.record_gif`)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from normrl.envs.recording import record_gif
from normrl.train.networks import initial_memory, policy_step


def greedy_policy(policy_params: dict):
    """``obs -> action`` for one episode: the network's most likely action (a recurrent
    network keeps its memory between the calls, so make one per episode)."""
    step = jax.jit(lambda obs, memory: policy_step(policy_params, obs[None], memory))
    memory = initial_memory(policy_params, 1)

    def act(obs) -> int:
        nonlocal memory
        logits, _, memory = step(np.asarray(obs), memory)
        return int(jnp.argmax(logits[0]))
    return act


def record_policy_gif(env, env_params, policy_params, path, *, seed: int = 0,
                      max_steps: int = 300, fps: float = 8.0) -> dict:
    return record_gif(env, env_params, str(path), seed=seed, policy=greedy_policy(policy_params),
                      max_steps=max_steps, fps=fps)
