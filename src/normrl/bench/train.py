"""Training throughput: PPO's paper and fast presets and independent PPO in the market, after
compilation (compile time apart), the fast preset with the one-step shield against without
it (PPO in the store, IPPO in the market), and the machine's fp32 and bf16 matmul
rooflines.

``python -m normrl.bench.train --before SRC`` times the fast preset with a trial per CPU
device (the "trial per core" figure) in this checkout and in the source tree ``SRC``
(another checkout's ``src``), in alternating child processes, for a before/after comparison
of a change to the environments or the trainer."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp

from normrl.bench.common import alternate_trees, median, timed
from normrl.functional.shield import step_keys
from normrl.train import ppo
from normrl.train.config import TrainConfig, with_preset
from normrl.train.devices import mesh_size, seed_mesh, shard_over_seeds
from normrl.train.ippo import IPPO
from normrl.train.networks import flops_per_forward
from normrl.train.ppo import init_vmapped, train_chunk_vmapped
from normrl.train.run import make_env, trainer_for

PAPER_TARGET, FAST_TARGET = 40_000, 300_000  # env steps/s, the presets' speed targets
SHIELD_TARGET = 0.5  # training throughput with --shield over without, at least
EXP5_SETTING = {"institution": "market", "view": "abstract", "reward": "transitions"}


def matmul_gflops(size: int = 1024, repeats: int = 20, rounds: int = 5,
                  dtype: str = "float32") -> float:
    """The GFLOP/s of a square matmul (``dtype`` operands, f32 sums), as jitted JAX runs it on
    this machine: the best of ``rounds`` (a ceiling; on a shared machine single rounds varied
    by 2x)."""
    a = jnp.ones((size, size), dtype)
    f = jax.jit(lambda x: jnp.dot(x, x, preferred_element_type=jnp.float32))
    f(a).block_until_ready()
    best = float("inf")
    for _ in range(rounds):
        start = time.perf_counter()
        for _ in range(repeats):
            f(a).block_until_ready()
        best = min(best, time.perf_counter() - start)
    return 2 * size**3 * repeats / best / 1e9


def preset_throughput(preset: str, env_id: str = "Store3-v0", chunks: int = 3,
                      updates_per_chunk: int = 4, multi_agent: bool = False, seeds: int = 1,
                      **overrides: Any) -> dict[str, Any]:
    """``seeds`` trials of ``preset`` (its defaults, except ``overrides``) as one program, as
    ``normrl train`` runs them (split over the CPU devices, see :mod:`normrl.train.devices`):
    the first chunk of updates compiles, the next ``chunks`` are timed one by one (the
    figure: the best), counting the env steps of every trial."""
    given = {"env": env_id, "preset": preset, "seeds": seeds, **overrides}
    config = with_preset(TrainConfig(**given), set(given) - {"preset"}).resolved()
    env, env_params = make_env(config)
    if multi_agent:
        trainer = IPPO(config, env, env_params, reset_ratio=config.reset_ratio)
    else:  # the same program as normrl train's, compiled once per process
        trainer = trainer_for(config)
    mesh = seed_mesh(seeds)
    keys = jax.random.split(jax.random.PRNGKey(0), seeds)
    runners = shard_over_seeds(ppo.init_vmapped(trainer, keys), mesh)
    start = time.perf_counter()
    runners, _ = ppo.train_chunk_vmapped(trainer, runners, updates_per_chunk, mesh)
    jax.block_until_ready(runners)
    compile_s = time.perf_counter() - start
    seconds = []
    for _ in range(chunks):
        start = time.perf_counter()
        runners, _ = ppo.train_chunk_vmapped(trainer, runners, updates_per_chunk, mesh)
        jax.block_until_ready(runners)
        seconds.append(time.perf_counter() - start)
    chunk_steps = updates_per_chunk * config.batch_size * seeds
    steps = chunks * chunk_steps
    agents = int(getattr(env, "num_agents", 1))
    forward = flops_per_forward(env.observation_size, env.num_actions, config.hidden)
    return {"env": env_id, "preset": preset, "precision": config.precision,
            # best chunk, as the other sections take the best of their rounds: a shared
            # machine only ever slows a chunk down; the mean is kept beside it
            "env_steps_per_s": chunk_steps / min(seconds),
            "mean_env_steps_per_s": steps / sum(seconds),
            "chunk_seconds": seconds,
            "compile_s": compile_s, "timed_env_steps": steps, "hidden": list(config.hidden),
            "num_envs": config.num_envs, "num_steps": config.num_steps, "epochs": config.epochs,
            "seeds": seeds, "devices": mesh_size(mesh), "agents": agents,
            "flops_per_env_step": forward * (1 + 3 * config.epochs) * agents,
            "observation_size": env.observation_size}


def _fast_trainer(env_id: str, multi_agent: bool, **overrides: Any):
    """The fast preset's trainer of ``env_id``: IPPO (``multi_agent``) as
    :func:`preset_throughput` builds it, else ``normrl train``'s program."""
    given = {"env": env_id, "preset": "fast", **overrides}
    config = with_preset(TrainConfig(**given), set(given) - {"preset"}).resolved()
    if not multi_agent:
        return trainer_for(config)
    env, env_params = make_env(config)
    return IPPO(config, env, env_params, reset_ratio=config.reset_ratio)


def shield_overhead(quick: bool, updates: int, env_id: str = "Store3-v0",
                    multi_agent: bool = False, **overrides: Any) -> dict[str, Any]:
    """The fast preset with ``--shield`` against the same preset without it, one trial each
    (PPO, or with ``multi_agent`` IPPO, whose shield simulates every joint action): both
    programs compiled first, then their chunks of ``updates`` updates interleaved (plain,
    shield, plain, ...), so that a shared machine's load falls on both alike. The figure is the
    median over the pairs of the shielded run's env steps/s over the plain run's. The plain
    PPO program is the one :func:`preset_throughput` times (compiled once per process)."""
    pairs, mesh, programs = (2 if quick else 5), seed_mesh(1), {}
    for name, shield in (("plain", False), ("shield", True)):
        trainer = _fast_trainer(env_id, multi_agent, shield=shield, **overrides)
        runners = init_vmapped(trainer, jax.random.split(jax.random.PRNGKey(0), 1))
        runners = jax.block_until_ready(train_chunk_vmapped(trainer, runners, updates, mesh)[0])
        programs[name] = [trainer, runners, []]
    for _ in range(pairs):
        for program in programs.values():
            trainer, runners, rates = program
            start = time.perf_counter()
            program[1] = jax.block_until_ready(train_chunk_vmapped(trainer, runners, updates,
                                                                   mesh)[0])
            rates.append(updates * trainer.config.batch_size / (time.perf_counter() - start))
    plain, shielded = programs["plain"][2], programs["shield"][2]
    agents = int(getattr(trainer.env, "num_agents", 1))
    return {"env": env_id, "pairs": pairs, "updates_per_chunk": updates,
            "plain_env_steps_per_s": plain, "shield_env_steps_per_s": shielded,
            "shield_over_plain": median([s / p for s, p in zip(shielded, plain)]),
            "num_actions": trainer.env.num_actions, "agents": agents,
            "simulated_per_step": trainer.env.num_actions ** agents,
            "mask_over_step": None if multi_agent else _mask_over_step(trainer,
                                                                       3 if quick else 20)}


def _mask_over_step(trainer, rounds: int, batch: int = 1024) -> float:
    """The time of the shield's masks of ``batch`` states over that of one step of each: what
    the shield adds to a rollout step, apart from how the two runs' episodes differ (a
    shielded run ends fewer episodes early, so it draws fewer resets)."""
    env, params, shield = trainer.env, trainer.env_params, trainer.shield
    keys = step_keys(jax.random.PRNGKey(0), batch)
    states = jax.vmap(env.reset, (0, None))(keys, params)[1]
    actions = jnp.zeros(batch, jnp.int32)
    step = jax.jit(jax.vmap(lambda k, s, a: env.step(k, s, a, params)[5]["ns"]))
    mask = jax.jit(jax.vmap(lambda k, s: shield.mask(k, s, params)))
    seconds = {}
    for name, run in (("step", lambda: step(keys, states, actions)),
                      ("mask", lambda: mask(keys, states))):
        jax.block_until_ready(run())
        seconds[name] = median(timed(lambda run=run: jax.block_until_ready(run()), rounds))
    return seconds["mask"] / seconds["step"]


def fast_updates(quick: bool) -> int:
    """Updates per timed chunk of the fast preset (the SB3 section reuses its program)."""
    return 4 if quick else 16


def train_section(quick: bool = False, log: Callable[[str], None] = print) -> dict[str, Any]:
    """Paper and fast presets on Store3-v0 (their default, machine-resolved matmul precision,
    and the paper preset in float32 beside it) and IPPO (fast) in Market-v0, side by side.
    FLOPs per env step: one actor+critic forward in the rollout, and per epoch a forward and a
    backward pass counted as 3 forwards."""
    gflops = {"float32": matmul_gflops(), "bfloat16": matmul_gflops(dtype="bfloat16")}
    chunks = 1 if quick else 3
    paper_updates = 1 if quick else 2
    paper = preset_throughput("paper", chunks=chunks, updates_per_chunk=paper_updates)
    # --quick keeps to the figures with a goal: each program here costs 6-8 s to compile
    paper32 = (paper if paper["precision"] == "float32" else None if quick else
               preset_throughput("paper", chunks=chunks, updates_per_chunk=paper_updates,
                                 precision="float32"))
    fast = preset_throughput("fast", chunks=chunks, updates_per_chunk=fast_updates(quick))
    market = None if quick else preset_throughput("fast", "Market-v0", chunks=chunks,
                                                  updates_per_chunk=8, multi_agent=True,
                                                  **EXP5_SETTING)
    shield = shield_overhead(quick, fast_updates(quick))
    market_shield = None if quick else shield_overhead(quick, 8, "Market-v0", multi_agent=True,
                                                       **EXP5_SETTING)
    per_core = _one_trial_per_core(chunks, paper_updates, fast_updates(quick))
    peak = {k: gflops[r["precision"]] for k, r in (("paper", paper), ("fast", fast))}
    fraction = paper["env_steps_per_s"] * paper["flops_per_env_step"] / (peak["paper"] * 1e9)
    # the most env steps/s the matmul rate allows each preset: its FLOPs alone, at peak
    ceiling = {k: peak[k] * 1e9 / r["flops_per_env_step"] for k, r in (("paper", paper),
                                                                      ("fast", fast))}
    runs = {"paper": paper, "fast": fast,
            **{f"{k}_all_cores": r for k, r in per_core.items() if isinstance(r, dict)}}
    if market is not None:
        runs["market_ippo"] = market
    if paper32 is not None and paper32 is not paper:
        runs["paper_float32"] = paper32
    quick_only = {"quick_skipped": "not measured with --quick"} if quick else {}
    for name, r in runs.items():
        log(f"{name:>13}, {r['env']:>10}: {r['env_steps_per_s']:>10,.0f} env steps/s "
            f"(compile {r['compile_s']:.1f} s; {r['precision']}; {r['agents']} agent(s), "
            f"{r['num_envs']} envs x {r['num_steps']} steps, hidden {r['hidden']}, "
            f"{r['epochs']} epochs, {r['seeds']} trial(s) on {r['devices']} device(s))")
    log(_shield_line(shield)
        + f"; the masks of a batch of states cost {shield['mask_over_step']:.1f} steps")
    if market_shield is not None:
        log(_shield_line(market_shield, "IPPO "))
    all_cores = {f"{k}_all_cores_env_steps_per_s": r["env_steps_per_s"]
                 for k, r in per_core.items() if isinstance(r, dict)}
    if "skipped" in per_core:
        log(f"one trial per core: skipped ({per_core['skipped']})")
        all_cores["all_cores_skipped"] = per_core["skipped"]
    log(f"matmul {gflops['float32']:.1f} GFLOP/s fp32, {gflops['bfloat16']:.1f} bf16; the paper "
        f"preset runs at {fraction:.0%} of its {paper['precision']} roofline "
        f"({paper['flops_per_env_step']:,} FLOP per env step); at that rate the network alone "
        f"allows {ceiling['paper']:,.0f} (paper) and {ceiling['fast']:,.0f} (fast) env steps/s")
    return {"paper_env_steps_per_s": paper["env_steps_per_s"],
            "fast_env_steps_per_s": fast["env_steps_per_s"], **all_cores,
            "paper_float32_env_steps_per_s": paper32 and paper32["env_steps_per_s"],
            "paper_precision": paper["precision"], "fast_precision": fast["precision"],
            "market_ippo_env_steps_per_s": market and market["env_steps_per_s"],
            "paper_compile_s": paper["compile_s"], "fast_compile_s": fast["compile_s"],
            "market_ippo_compile_s": market and market["compile_s"], **quick_only,
            "paper_roofline_fraction": fraction, "matmul_gflops": gflops["float32"],
            "matmul_bf16_gflops": gflops["bfloat16"],
            "fast_roofline_fraction": fast["env_steps_per_s"] / ceiling["fast"],
            "paper_roofline_env_steps_per_s": ceiling["paper"],
            "fast_roofline_env_steps_per_s": ceiling["fast"],
            "shield_over_plain": shield["shield_over_plain"],
            "market_ippo_shield_over_plain": market_shield and market_shield["shield_over_plain"],
            "market_shield": market_shield,
            "shield_mask_over_step": shield["mask_over_step"], "shield": shield,
            "paper_target": PAPER_TARGET, "fast_target": FAST_TARGET,
            "shield_target": SHIELD_TARGET, "runs": runs}


def _shield_line(shield: dict[str, Any], trainer: str = "") -> str:
    return (f"{trainer}--shield / without (fast, {shield['env']}, {shield['pairs']} interleaved "
            f"pairs of {shield['updates_per_chunk']} updates, each step simulating all "
            f"{shield['simulated_per_step']} (joint) actions): x{shield['shield_over_plain']:.2f} "
            "(pairs: " + ", ".join(f"{s / p:.2f}" for s, p in zip(
                shield["shield_env_steps_per_s"], shield["plain_env_steps_per_s"])) + ")")


def _one_trial_per_core(chunks: int, paper_chunk: int, fast_chunk: int) -> dict[str, Any]:
    """Both presets with as many trials as CPU devices, one per device (how ``normrl train
    --seeds 10`` uses a machine: its seeds split over the devices), or why not."""
    devices = len(jax.devices())
    if devices < 2:
        return {"skipped": f"{devices} {jax.default_backend()} device; `normrl bench` asks for "
                           "one CPU device per core before JAX starts (normrl.train.devices)"}
    return {"paper": preset_throughput("paper", chunks=chunks, updates_per_chunk=paper_chunk,
                                       seeds=devices),
            "fast": preset_throughput("fast", chunks=chunks, updates_per_chunk=fast_chunk,
                                      seeds=devices)}


# a child's devices are set before it imports JAX, as the ``normrl`` command sets them
_TREE_CHILD = ("import json; from normrl.train.devices import request_host_devices; "
               "request_host_devices(); import jax; "
               "from normrl.bench.train import preset_throughput; "
               "print(json.dumps(preset_throughput('fast', {env_id!r}, chunks={chunks}, "
               "updates_per_chunk={updates}, seeds=len(jax.devices()))))")


def before_after(before_src: str, env_id: str = "Store3-v0", updates: int = 8,
                 chunks: int = 3, rounds: int = 2,
                 log: Callable[[str], None] = print) -> dict[str, Any]:
    """The fast preset on ``env_id``, one trial per CPU device, in child processes of this
    checkout and of ``before_src``, alternating (before, after, before, ...): each side's
    figure is its best chunk over the rounds, ``ratio`` after / before of those, and
    ``round_ratios`` the same per round (a round: one child of each)."""
    code = _TREE_CHILD.format(env_id=env_id, chunks=chunks, updates=updates)
    runs = alternate_trees(before_src, code, rounds)
    best = {side: max(r["env_steps_per_s"] for r in rs) for side, rs in runs.items()}
    round_ratios = [a["env_steps_per_s"] / b["env_steps_per_s"]
                    for b, a in zip(runs["before"], runs["after"])]
    trials = runs["after"][0]["seeds"]
    log(f"fast preset, {env_id}, {trials} trials (one per device): before "
        f"{best['before']:,.0f}  after {best['after']:,.0f} env steps/s (best chunk of "
        f"{rounds} children each), after / before {best['after'] / best['before']:.3f} "
        f"(rounds: {', '.join(f'{r:.2f}' for r in round_ratios)})")
    return {"env": env_id, "trials": trials, "updates_per_chunk": updates, "chunks": chunks,
            "rounds": rounds, **best, "ratio": best["after"] / best["before"],
            "round_ratios": round_ratios, "median_round_ratio": median(round_ratios),
            "runs": runs}


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(
        description="the fast preset, a trial per CPU device, in this checkout and another tree")
    parser.add_argument("--before", required=True, help="the other checkout's src directory")
    parser.add_argument("--env", default="Store3-v0")
    parser.add_argument("--updates", type=int, default=8, help="updates per timed chunk")
    parser.add_argument("--chunks", type=int, default=3, help="timed chunks per child")
    parser.add_argument("--rounds", type=int, default=2, help="children of each tree")
    args = parser.parse_args()
    before_after(args.before, args.env, args.updates, args.chunks, args.rounds)
