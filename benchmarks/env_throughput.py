"""Environment + monitor throughput, rendering speed and planner time; prints the figures.

    python benchmarks/env_throughput.py [--envs 1024 4096] [--steps 200] [--quick]

Steps/s is :func:`normrl.bench.envs.env_throughput`: environment steps (each a world step,
the monitor's update, the norm reward and the observation) of a jitted ``lax.scan`` over
``batch_step_autoreset`` with random actions, compilation excluded, with the ``adherence``
reward (random episodes run to the time limit) and with ``restart_after_violation`` (random
episodes end every few steps, so resets dominate), exact (reset_ratio 1) and with optimistic
resets (reset_ratio 16). Figures go to docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import jax

from normrl.bench.envs import env_throughput
from normrl.envs.registry import ENV_IDS, make

SETUPS = {"Store3-v0": {}, "Store-v0": {}, "Store-v0 (abstract, 5 norms)":
          {"view": "abstract", "institution": "store"}, "FactoryYard-v0": {}}


def throughput(env_id: str, kwargs: dict, num_envs: int, steps: int,
               reset_ratio: int = 1) -> float:
    return env_throughput(env_id, num_envs, steps, repeats=1, reset_ratio=reset_ratio,
                          **kwargs)["steps_per_s"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", type=int, nargs="+", default=[1024, 4096])
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--quick", action="store_true", help="fewer envs and steps (a smoke run)")
    args = parser.parse_args()
    if args.quick:
        args.envs, args.steps = [256], 20
    print(f"jax {jax.__version__} on {jax.devices()[0].platform}, {os.cpu_count()} CPU cores, "
          f"{platform.machine()}")
    for label, kwargs in SETUPS.items():
        name = label.split(" ")[0]
        if name not in ENV_IDS:
            continue
        try:
            env, params = make(name, **kwargs)
        except (ImportError, ModuleNotFoundError) as error:
            print(f"{label}: skipped ({error})")
            continue
        for n in args.envs:
            exact = throughput(name, kwargs, n, args.steps)
            print(f"{label:30s} {n:5d} envs, adherence reward:        {exact:12,.0f} steps/s")
        restart = dict(kwargs, reward="restart_after_violation")
        for ratio in (1, 16):
            rate = throughput(name, restart, args.envs[-1], args.steps, ratio)
            print(f"{label:30s} {args.envs[-1]:5d} envs, restart_after_violation, "
                  f"reset_ratio {ratio:2d}: {rate:12,.0f} steps/s")
        _, state = env.jit_reset(jax.random.key(0), params)
        env.render(env.jit_step(jax.random.key(0), state, 0, params)[1])  # compile both
        count = 10 if args.quick else 50
        start = time.perf_counter()
        for i in range(count):
            state = env.jit_step(jax.random.key(i), state, i % env.num_actions, params)[1]
            env.render(state)
        print(f"{label:30s} rendering: {count / (time.perf_counter() - start):8.1f} frames/s "
              "(one env: a jitted step and its picture)")
        _, state = jax.jit(env.reset)(jax.random.key(0), params)
        env.plan(params, state)  # compile the planner's expander
        times, lengths = [], []
        for seed in range(1, 4):
            _, state = jax.jit(env.reset)(jax.random.key(seed), params)
            plan = env.plan(params, state)
            times.append(plan.seconds)
            lengths.append(len(plan))
        print(f"{label:32s} planner: {sum(times) / len(times) * 1000:8.1f} ms per plan "
              f"(plan lengths {lengths})")


if __name__ == "__main__":
    main()
