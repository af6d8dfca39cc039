"""A trained policy's episode as a GIF (``normrl train`` writes one at the end of a run;
``normrl render --checkpoint`` plays any checkpoint)."""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp

from normrl.envs.drawing import write_gif
from normrl.train.networks import actor_critic


def record_policy_gif(env, env_params, policy_params, path: str | Path, *, seed: int = 0,
                      max_steps: int = 300, fps: float = 8.0, greedy: bool = True) -> dict:
    """Play one episode with the policy (rendering is host-side, one frame per step)."""
    @jax.jit
    def act(obs, key):
        logits, _ = actor_critic(policy_params, obs)
        return jnp.argmax(logits) if greedy else jax.random.categorical(key, logits)

    key = jax.random.PRNGKey(seed)
    reset_key, key = jax.random.split(key)
    obs, state = env.jit_reset(reset_key, env_params)
    frames, total, adhered = [env.render(state)], 0.0, False
    for _ in range(max_steps):
        key, act_key, step_key = jax.random.split(key, 3)
        action = int(act(obs, act_key))
        obs, state, reward, terminated, truncated, info = env.jit_step(step_key, state, action,
                                                                       env_params)
        total += float(reward)
        adhered = bool(info["adheres"])
        frames.append(env.render(state, (f"action {env.action_names[action]}",
                                         f"return {total:+.4f}")))
        if bool(terminated) or bool(truncated):
            break
    write_gif(frames, str(path), fps)
    return {"frames": len(frames), "return": total, "adhered": adhered, "path": str(path)}
