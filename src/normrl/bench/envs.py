"""Environment + monitor steps/s: a jitted ``lax.scan`` over ``batch_step_autoreset`` with
random actions, compilation timed apart. Each step is a world step of every environment, the
monitor's update, the norm reward and the observation.

Side by side in the same run:

* each lattice world through the norm wrapper (``normrl.make``) and alone (the label-emitting
  world, whose frame nobody reads): what the norm layer costs;
* a third-party JAX environment (gymnax's CartPole-v1, or a plain cart-pole without gymnax:
  :mod:`normrl.bench.plain`) raw and wrapped with a 3-norm institution, in the same loop
  (target: wrapped >= 0.7 x raw), timed in CPU time of the process (the machine may be shared).

``python -m normrl.bench.envs --before SRC`` times the registered worlds of this checkout and
of the source tree ``SRC`` (another checkout's ``src``) in alternating child processes, for a
before/after comparison of a change to the environments.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp

from normrl.bench.common import alternate_trees
from normrl.bench.plain import wrapped
from normrl.functional.base import batch_step_autoreset
from normrl.envs.registry import make

# (key in the JSON, environment id, make() keywords)
SETUPS = (("store", "Store-v0", {}), ("store3", "Store3-v0", {}),
          ("factory", "FactoryYard-v0", {}), ("market", "Market-v0", {}))
WRAPPED_WORLDS = SETUPS[:3]


def _program(env, num_envs: int, steps: int, reset_ratio: int, agents: int):
    """``(start, run)``, jitted once per environment object and shape, so that the rounds of a
    measurement reuse one compilation: ``start(key, params)`` resets the batch, ``run(carry,
    params)`` steps it ``steps`` times and returns the carry to go on from."""
    key = (id(env), num_envs, steps, reset_ratio, agents)
    if key in _PROGRAMS:
        return _PROGRAMS[key][1]
    action_shape = (num_envs, agents) if agents > 1 else (num_envs,)

    @jax.jit
    def start(key, params):
        key, k_reset = jax.random.split(key)
        obs, state = jax.vmap(env.reset, (0, None))(jax.random.split(k_reset, num_envs),
                                                    params)
        return state, key, jnp.zeros_like(obs), jnp.zeros(action_shape, jnp.float32)

    @jax.jit
    def run(carry, params):
        def body(carry, _):
            state, key, obs_total, reward_total = carry
            key, k_act, k_step = jax.random.split(key, 3)
            actions = jax.random.randint(k_act, action_shape, 0, env.num_actions)
            out = batch_step_autoreset(env, k_step, state, actions, params, reset_ratio)
            # the outputs go into running totals, as a rollout writes them into its buffer: XLA
            # would drop an unused observation (the sensor rays), and a sum per step would time
            # XLA's reduction of whatever it fuses into it
            return (out[1], key, obs_total + out[0], reward_total + out[2]), None

        return jax.lax.scan(body, carry, None, length=steps)[0]

    _PROGRAMS[key] = (env, (start, run))  # the env is kept alive, so its id stays its own
    return start, run


_PROGRAMS: dict[tuple, tuple[Any, Any]] = {}


def _warmed(env, params, num_envs: int, steps: int, reset_ratio: int, agents: int):
    """``(run, carry, compile_s)``: the compiled run and a batch already ``steps`` steps past
    its start, where every episode is young and none ends (no reset is computed then), so
    that the timed calls see steady state."""
    start, run = _program(env, num_envs, steps, reset_ratio, agents)
    begin = time.perf_counter()
    carry = jax.block_until_ready(run(start(jax.random.key(0), params), params))
    return run, carry, time.perf_counter() - begin


def throughput(env, params, num_envs: int = 4096, steps: int = 200, repeats: int = 3,
               reset_ratio: int = 1, agents: int = 1,
               clock: Callable[[], float] = time.perf_counter) -> dict[str, Any]:
    """Steps/s of any functional environment at ``num_envs``, random actions, auto-reset
    (``clock``: wall time, or ``time.process_time`` for the CPU time of the process), best of
    ``repeats`` calls in steady state."""
    run, carry, compile_s = _warmed(env, params, num_envs, steps, reset_ratio, agents)
    times = []
    for _ in range(repeats):
        begin = clock()
        carry = jax.block_until_ready(run(carry, params))
        times.append(clock() - begin)
    return {"num_envs": num_envs, "steps": steps, "agents": agents, "compile_s": compile_s,
            "times_s": times, "steps_per_s": num_envs * steps / min(times)}


def env_throughput(env_id: str, num_envs: int = 4096, steps: int = 200, repeats: int = 3,
                   reset_ratio: int = 1, **make_kwargs) -> dict[str, Any]:
    env, params = make(env_id, **make_kwargs)
    agents = int(getattr(env, "num_agents", 1))
    return {"env": env_id, **throughput(env, params, num_envs, steps, repeats, reset_ratio,
                                        agents)}


def side_by_side(base: tuple[Any, Any], other: tuple[Any, Any], num_envs: int = 4096,
                 steps: int = 200, rounds: int = 7, agents: int = 1) -> dict[str, Any]:
    """Two functional environments ``(env, params)`` in alternating calls (base, other, base,
    ...), each in CPU time of the process, so that a shared machine's load falls on both
    alike: ``ratio`` is the median of the rounds' ``other / base`` steps/s (its range beside
    it), each side's steps/s its best call."""
    runs = [[*_warmed(env, params, num_envs, steps, 1, agents)[:2], params]
            for env, params in (base, other)]
    times: list[list[float]] = [[], []]
    for _ in range(rounds):
        for entry, taken in zip(runs, times):
            run, carry, params = entry
            begin = time.process_time()
            entry[1] = jax.block_until_ready(run(carry, params))
            taken.append(time.process_time() - begin)
    ratios = sorted(b / o for b, o in zip(*times))
    return {"num_envs": num_envs, "steps": steps, "rounds": rounds,
            "base_steps_per_s": num_envs * steps / min(times[0]),
            "other_steps_per_s": num_envs * steps / min(times[1]),
            "ratio": statistics.median(ratios), "ratio_range": (ratios[0], ratios[-1]),
            "times_s": times}


def plain_versus_wrapped(num_envs: int = 4096, steps: int = 200,
                         rounds: int = 7) -> dict[str, Any]:
    """Cart-pole raw and wrapped with a 3-norm institution, :func:`side_by_side`."""
    name, raw, raw_params, env, params = wrapped()
    run = side_by_side((raw, raw_params), (env, params), num_envs, steps, rounds)
    return {"env": name, "norms": env.num_norms, **run,
            "raw_steps_per_s": run["base_steps_per_s"],
            "wrapped_steps_per_s": run["other_steps_per_s"]}


def env_section(num_envs: int = 4096, steps: int = 200, repeats: int = 3,
                log: Callable[[str], None] = print) -> dict[str, Any]:
    """Every environment at ``num_envs``, the adherence reward (random episodes run long, so
    the figure is stepping, not resetting). A lattice world's figure is its best call through
    the wrapper, in alternation with the world alone (:func:`side_by_side`, ``2 * repeats + 1``
    rounds); the market's the best of ``repeats`` calls."""
    figures: dict[str, Any] = {"num_envs": num_envs, "steps": steps, "runs": {}}
    rounds = 2 * repeats + 1
    for key, env_id, kwargs in SETUPS:
        env, params = make(env_id, **kwargs)
        if (key, env_id, kwargs) in WRAPPED_WORLDS:
            run = side_by_side((env.env, params.inner), (env, params), num_envs, steps, rounds)
            figures[f"{key}_steps_per_s"] = run["other_steps_per_s"]
            figures[f"{key}_world_steps_per_s"] = run["base_steps_per_s"]
            figures[f"{key}_wrapped_over_world"] = run["ratio"]
            log(f"{env_id:>15}: {run['other_steps_per_s']:>12,.0f} env steps/s at {num_envs} "
                f"envs; world alone {run['base_steps_per_s']:>12,.0f}; wrapped / alone "
                f"{run['ratio']:.2f} (rounds {run['ratio_range'][0]:.2f}-"
                f"{run['ratio_range'][1]:.2f})")
        else:
            agents = int(getattr(env, "num_agents", 1))
            run = throughput(env, params, num_envs, steps, repeats, agents=agents)
            figures[f"{key}_steps_per_s"] = run["steps_per_s"]
            log(f"{env_id:>15}: {run['steps_per_s']:>12,.0f} env steps/s at {num_envs} envs "
                f"(compile {run['compile_s']:.1f} s)")
        figures["runs"][key] = {"env": env_id, **run}
    plain = plain_versus_wrapped(num_envs, steps, rounds)
    figures["plain"] = plain
    figures["plain_raw_steps_per_s"] = plain["raw_steps_per_s"]
    figures["plain_wrapped_steps_per_s"] = plain["wrapped_steps_per_s"]
    figures["plain_wrapped_ratio"] = plain["ratio"]
    log(f"{plain['env']}: raw {plain['raw_steps_per_s']:,.0f} steps/s, wrapped with "
        f"{plain['norms']} norms {plain['wrapped_steps_per_s']:,.0f} steps/s, ratio "
        f"{plain['ratio']:.2f} (rounds {plain['ratio_range'][0]:.2f}-"
        f"{plain['ratio_range'][1]:.2f}) at {num_envs} envs")
    return figures


def before_after(before_src: str, num_envs: int = 4096, steps: int = 200, repeats: int = 3,
                 rounds: int = 2, log: Callable[[str], None] = print) -> dict[str, Any]:
    """Each lattice world of this checkout and of ``before_src``, alternating, best of
    ``rounds`` child processes each: ``{key: {before, after, ratio}}``."""
    figures: dict[str, Any] = {}
    for key, env_id, _ in WRAPPED_WORLDS:
        code = ("import json, sys; from normrl.bench.envs import env_throughput; "
                f"print(json.dumps(env_throughput({env_id!r}, {num_envs}, {steps}, {repeats})))")
        runs = alternate_trees(before_src, code, rounds)
        best = {side: max(r["steps_per_s"] for r in rs) for side, rs in runs.items()}
        figures[key] = dict(best, ratio=best["after"] / best["before"])
        log(f"{env_id:>15}: before {best['before']:>12,.0f}  after {best['after']:>12,.0f} "
            f"steps/s at {num_envs} envs, after / before {figures[key]['ratio']:.3f}")
    return figures


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", required=True, help="the other checkout's src directory")
    parser.add_argument("--envs", type=int, default=4096)
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--rounds", type=int, default=2)
    args = parser.parse_args()
    before_after(args.before, args.envs, args.steps, rounds=args.rounds)
