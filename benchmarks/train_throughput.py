"""PPO training throughput of the paper and fast presets, side by side in one run.

    python benchmarks/train_throughput.py [--quick] [--env Store3-v0] [--json FILE]

For each preset: compile time (the first chunk of updates) and env-steps/s after
compilation, one trial, abstract view, restart_after_violation. Also the machine's measured
fp32 matmul GFLOP/s and the fraction of that roofline the paper preset reaches, from the
network FLOPs per env step (one actor+critic forward in the rollout, and per epoch a forward
and a backward pass, counted as 3 forwards).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import jax
import jax.numpy as jnp

from normrl.train.config import TrainConfig, with_preset
from normrl.train.networks import flops_per_forward
from normrl.train.ppo import PPO, init_vmapped, train_chunk_vmapped
from normrl.train.run import make_env


def matmul_gflops(size: int = 1024, repeats: int = 20) -> float:
    a = jnp.ones((size, size), jnp.float32)
    f = jax.jit(lambda x: x @ x)
    f(a).block_until_ready()
    start = time.perf_counter()
    for _ in range(repeats):
        f(a).block_until_ready()
    return 2 * size**3 * repeats / (time.perf_counter() - start) / 1e9


def measure(preset: str, env_id: str, chunks: int, updates_per_chunk: int) -> dict:
    config = with_preset(TrainConfig(env=env_id, preset=preset, seeds=1), {"env", "seeds"})
    env, env_params = make_env(config)
    trainer = PPO(config, env, env_params)
    runners = init_vmapped(trainer, jax.random.split(jax.random.PRNGKey(0), 1))
    start = time.perf_counter()
    runners, _ = train_chunk_vmapped(trainer, runners, updates_per_chunk)
    jax.block_until_ready(runners)
    compile_seconds = time.perf_counter() - start
    start = time.perf_counter()
    for _ in range(chunks):
        runners, _ = train_chunk_vmapped(trainer, runners, updates_per_chunk)
    jax.block_until_ready(runners)
    seconds = time.perf_counter() - start
    steps = chunks * updates_per_chunk * config.batch_size
    forward = flops_per_forward(env.observation_size, env.num_actions, config.hidden)
    flops_per_step = forward * (1 + 3 * config.epochs)
    return {"env_steps_per_s": steps / seconds, "compile_s": compile_seconds,
            "hidden": list(config.hidden), "num_envs": config.num_envs,
            "num_steps": config.num_steps, "flops_per_env_step": flops_per_step,
            "observation_size": env.observation_size}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="Store3-v0")
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    chunks = 1 if args.quick else 3
    gflops = matmul_gflops()
    results = {"machine": {"cpus": os.cpu_count(), "jax": jax.__version__,
                           "device": jax.devices()[0].platform, "processor": platform.processor()},
               "matmul_gflops": gflops}
    # the paper preset's updates are 16x larger: fewer of them per chunk
    for preset, updates in (("paper", 1 if args.quick else 2), ("fast", 4 if args.quick else 16)):
        results[preset] = measure(preset, args.env, chunks, updates)
    paper = results["paper"]
    results["paper_roofline_fraction"] = (paper["env_steps_per_s"] * paper["flops_per_env_step"]
                                          / (gflops * 1e9))
    results["fast_over_paper"] = results["fast"]["env_steps_per_s"] / paper["env_steps_per_s"]
    print(f"matmul fp32: {gflops:.1f} GFLOP/s")
    for preset in ("paper", "fast"):
        r = results[preset]
        print(f"{preset:5s}: {r['env_steps_per_s']:>10,.0f} env-steps/s after compilation "
              f"(compile {r['compile_s']:.1f} s; {r['num_envs']} envs x {r['num_steps']} steps, "
              f"hidden {r['hidden']})")
    print(f"paper preset: {results['paper_roofline_fraction']:.1%} of the matmul roofline "
          f"({paper['flops_per_env_step']:,} FLOP per env step)")
    if args.json:
        args.json.write_text(json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()
