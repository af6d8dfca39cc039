"""Training throughput: PPO's paper and fast presets and independent PPO in the market, after
compilation (compile time apart), and the machine's fp32 matmul roofline."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

PAPER_TARGET, FAST_TARGET = 40_000, 300_000  # env steps/s (issue 4)
EXP5_SETTING = {"institution": "market", "view": "abstract", "reward": "transitions"}


def matmul_gflops(size: int = 1024, repeats: int = 20, rounds: int = 5) -> float:
    """The fp32 GFLOP/s of a square matmul, as jitted JAX runs it on this machine: the best
    of ``rounds`` (it is a ceiling; on a shared machine single rounds varied by 2x)."""
    import jax
    import jax.numpy as jnp

    a = jnp.ones((size, size), jnp.float32)
    f = jax.jit(lambda x: x @ x)
    f(a).block_until_ready()
    best = float("inf")
    for _ in range(rounds):
        start = time.perf_counter()
        for _ in range(repeats):
            f(a).block_until_ready()
        best = min(best, time.perf_counter() - start)
    return 2 * size**3 * repeats / best / 1e9


def preset_throughput(preset: str, env_id: str = "Store3-v0", chunks: int = 3,
                      updates_per_chunk: int = 4, multi_agent: bool = False,
                      **overrides: Any) -> dict[str, Any]:
    """One trial of ``preset`` (its defaults, except ``overrides``): the first chunk of
    updates compiles, the next ``chunks`` are timed."""
    import jax

    from normrl.train.config import TrainConfig, with_preset
    from normrl.train.networks import flops_per_forward
    from normrl.train.ppo import init_vmapped, train_chunk_vmapped
    from normrl.train.run import make_env, trainer_for

    given = {"env": env_id, "preset": preset, "seeds": 1, **overrides}
    config = with_preset(TrainConfig(**given), set(given) - {"preset"})
    env, env_params = make_env(config)
    if multi_agent:
        from normrl.train.ippo import IPPO

        trainer = IPPO(config, env, env_params, reset_ratio=config.reset_ratio)
    else:  # the same program as normrl train's, compiled once per process
        trainer = trainer_for(config)
    runners = init_vmapped(trainer, jax.random.split(jax.random.PRNGKey(0), 1))
    start = time.perf_counter()
    runners, _ = train_chunk_vmapped(trainer, runners, updates_per_chunk)
    jax.block_until_ready(runners)
    compile_s = time.perf_counter() - start
    start = time.perf_counter()
    for _ in range(chunks):
        runners, _ = train_chunk_vmapped(trainer, runners, updates_per_chunk)
    jax.block_until_ready(runners)
    seconds = time.perf_counter() - start
    steps = chunks * updates_per_chunk * config.batch_size
    agents = int(getattr(env, "num_agents", 1))
    forward = flops_per_forward(env.observation_size, env.num_actions, config.hidden)
    return {"env": env_id, "preset": preset, "env_steps_per_s": steps / seconds,
            "compile_s": compile_s, "timed_env_steps": steps, "hidden": list(config.hidden),
            "num_envs": config.num_envs, "num_steps": config.num_steps, "epochs": config.epochs,
            "agents": agents, "flops_per_env_step": forward * (1 + 3 * config.epochs) * agents,
            "observation_size": env.observation_size}


def fast_updates(quick: bool) -> int:
    """Updates per timed chunk of the fast preset (the SB3 section reuses its program)."""
    return 4 if quick else 16


def train_section(quick: bool = False, log: Callable[[str], None] = print) -> dict[str, Any]:
    """Paper and fast presets on Store3-v0 and IPPO (fast) in Market-v0, side by side. FLOPs
    per env step: one actor+critic forward in the rollout, and per epoch a forward and a
    backward pass counted as 3 forwards."""
    gflops = matmul_gflops()
    chunks = 1 if quick else 3
    paper = preset_throughput("paper", chunks=chunks, updates_per_chunk=1 if quick else 2)
    fast = preset_throughput("fast", chunks=chunks, updates_per_chunk=fast_updates(quick))
    market = preset_throughput("fast", "Market-v0", chunks=chunks,
                               updates_per_chunk=2 if quick else 8, multi_agent=True,
                               **EXP5_SETTING)
    fraction = paper["env_steps_per_s"] * paper["flops_per_env_step"] / (gflops * 1e9)
    # the most env steps/s the matmul rate allows each preset: its FLOPs alone, at peak
    ceiling = {r["preset"]: gflops * 1e9 / r["flops_per_env_step"] for r in (paper, fast)}
    for r in (paper, fast, market):
        log(f"{r['preset']:>5} preset, {r['env']:>10}: {r['env_steps_per_s']:>10,.0f} env steps/s "
            f"(compile {r['compile_s']:.1f} s; {r['agents']} agent(s), {r['num_envs']} envs x "
            f"{r['num_steps']} steps, hidden {r['hidden']}, {r['epochs']} epochs)")
    log(f"matmul fp32 {gflops:.1f} GFLOP/s; the paper preset runs at {fraction:.0%} of that "
        f"roofline ({paper['flops_per_env_step']:,} FLOP per env step); at that rate the "
        f"network alone allows {ceiling['paper']:,.0f} (paper) and {ceiling['fast']:,.0f} (fast) "
        "env steps/s")
    return {"paper_env_steps_per_s": paper["env_steps_per_s"],
            "fast_env_steps_per_s": fast["env_steps_per_s"],
            "market_ippo_env_steps_per_s": market["env_steps_per_s"],
            "paper_compile_s": paper["compile_s"], "fast_compile_s": fast["compile_s"],
            "market_ippo_compile_s": market["compile_s"],
            "paper_roofline_fraction": fraction, "matmul_gflops": gflops,
            "fast_roofline_fraction": fast["env_steps_per_s"] / ceiling["fast"],
            "paper_roofline_env_steps_per_s": ceiling["paper"],
            "fast_roofline_env_steps_per_s": ceiling["fast"],
            "paper_target": PAPER_TARGET, "fast_target": FAST_TARGET,
            "runs": {"paper": paper, "fast": fast, "market_ippo": market}}
