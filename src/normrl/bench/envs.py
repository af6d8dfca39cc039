"""Environment + monitor steps/s: a jitted ``lax.scan`` over ``batch_step_autoreset`` with
random actions, compilation timed apart. Each step is a world step of every environment, the
monitor's update, the norm reward and the observation."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

# (key in the JSON, environment id, make() keywords)
SETUPS = (("store", "Store-v0", {}), ("store3", "Store3-v0", {}),
          ("factory", "FactoryYard-v0", {}), ("market", "Market-v0", {}))


def env_throughput(env_id: str, num_envs: int = 4096, steps: int = 200, repeats: int = 3,
                   reset_ratio: int = 1, **make_kwargs) -> dict[str, Any]:
    import jax

    from normrl.envs.base import batch_step_autoreset
    from normrl.envs.registry import make

    env, params = make(env_id, **make_kwargs)
    agents = int(getattr(env, "num_agents", 1))
    action_shape = (num_envs, agents) if env_id == "Market-v0" else (num_envs,)

    @jax.jit
    def run(key):
        _, state = jax.vmap(env.reset, (0, None))(jax.random.split(key, num_envs), params)

        def body(carry, _):
            state, key = carry
            key, k_act, k_step = jax.random.split(key, 3)
            actions = jax.random.randint(k_act, action_shape, 0, env.num_actions)
            out = batch_step_autoreset(env, k_step, state, actions, params, reset_ratio)
            # consume the observation too: XLA would drop an unused one (the sensor rays)
            return (out[1], key), out[2].sum() + out[0].sum()

        _, rewards = jax.lax.scan(body, (state, key), None, length=steps)
        return rewards.sum()

    start = time.perf_counter()
    run(jax.random.key(0)).block_until_ready()
    compile_s = time.perf_counter() - start
    times = []
    for i in range(repeats):
        start = time.perf_counter()
        run(jax.random.key(i + 1)).block_until_ready()
        times.append(time.perf_counter() - start)
    best = min(times)
    return {"env": env_id, "num_envs": num_envs, "steps": steps, "agents": agents,
            "compile_s": compile_s, "times_s": times, "steps_per_s": num_envs * steps / best}


def env_section(num_envs: int = 4096, steps: int = 200, repeats: int = 3,
                log: Callable[[str], None] = print) -> dict[str, Any]:
    """Every environment at ``num_envs``, the adherence reward (random episodes run long, so
    the figure is stepping, not resetting). Best of ``repeats`` calls."""
    figures: dict[str, Any] = {"num_envs": num_envs, "steps": steps, "runs": {}}
    for key, env_id, kwargs in SETUPS:
        run = env_throughput(env_id, num_envs, steps, repeats, **kwargs)
        figures["runs"][key] = run
        figures[f"{key}_steps_per_s"] = run["steps_per_s"]
        log(f"{env_id:>15}: {run['steps_per_s']:>12,.0f} env steps/s at {num_envs} envs "
            f"(compile {run['compile_s']:.1f} s)")
    return figures
