"""Playing one episode and recording its pictures: random actions, the planner's plan, or
any policy given as a function from observation to action (a trained network, say)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal

import jax
import numpy as np

from normrl.envs.drawing import write_gif

Policy = Literal["random", "planner"] | Callable[[np.ndarray], int]


def play(env, params, key: jax.Array, policy: Policy = "random", max_steps: int = 300):
    """``(frames, total reward, adhered)`` of one episode, at most ``max_steps`` long."""
    reset_key, key = jax.random.split(key)
    obs, state = env.jit_reset(reset_key, params)
    if policy == "planner":
        plan = list(env.plan(params, state).actions)
        choose = lambda t, _obs: plan[t]
        max_steps = min(max_steps, len(plan))
    elif policy == "random":
        draws = np.asarray(jax.random.randint(key, (max_steps,), 0, env.num_actions)).tolist()
        choose = lambda t, _obs: draws[t]
    elif callable(policy):
        choose = lambda _t, obs: int(policy(np.asarray(obs)))
    else:
        raise ValueError(f"unknown policy {policy!r}; expected random, planner or a function")
    frames, total, adhered = [env.render(state)], 0.0, False
    for t in range(max_steps):
        action = choose(t, obs)
        obs, state, reward, terminated, truncated, info = env.jit_step(key, state, action, params)
        total += float(reward)
        adhered = bool(info["adheres"])
        frames.append(env.render(state, (f"action {env.action_names[action]}",
                                         f"return {total:+.4f}")))
        if bool(terminated) or bool(truncated):
            break
    return frames, total, adhered


def record_gif(env, params, path: str, *, seed: int = 0, policy: Policy = "random",
               max_steps: int = 300, fps: float = 8.0) -> dict:
    """Write a GIF of one episode; returns a summary (frames, return, adhered)."""
    frames, total, adhered = play(env, params, jax.random.key(seed), policy, max_steps)
    write_gif(frames, path, fps)
    return {"frames": len(frames), "return": total, "adhered": adhered, "path": path}
