"""``normrl bench [--quick] [--json FILE] [--only SECTION ...] [--plot PNG]``."""

from __future__ import annotations

import sys
from typing import Any, Literal, NamedTuple

from normrl._io import write_json_atomic
from normrl import bench as sections
from normrl.errors import EXIT_INTERNAL_ERROR, NormrlError


class Row(NamedTuple):
    section: str
    key: str
    label: str
    goal: float | None = None
    sense: Literal["min", "max"] | None = None  # goal met when the value is at least / most it
    skip_key: str | None = None  # the section's key that says why the figure is missing


_REELAY, _CORES = "reelay_skipped", "all_cores_skipped"
_ROWS = (
    Row("monitor", "norm_updates_per_s", "norm updates/s (Store, 5 norms)", 20e6, "min"),
    Row("monitor", "cost_ratio", "cost per step, longest T / shortest T", 1.1, "max"),
    Row("monitor", "reelay_events_per_s", "reelay events/s (before)", skip_key=_REELAY),
    Row("monitor", "ratio_vs_reelay", "normrl / reelay events/s", 20.0, "min", _REELAY),
    Row("env", "store_steps_per_s", "Store-v0 env steps/s", 1e6, "min"),
    Row("env", "store3_steps_per_s", "Store3-v0 env steps/s", 1e6, "min"),
    Row("env", "factory_steps_per_s", "FactoryYard-v0 env steps/s", 1e6, "min"),
    Row("env", "market_steps_per_s", "Market-v0 env steps/s"),
    Row("env", "store_wrapped_over_world", "Store-v0 through the norm wrapper / world alone"),
    Row("env", "store3_wrapped_over_world", "Store3-v0 through the norm wrapper / world alone"),
    Row("env", "factory_wrapped_over_world",
        "FactoryYard-v0 through the norm wrapper / world alone"),
    Row("env", "plain_raw_steps_per_s", "third-party JAX cart-pole steps/s, raw (CPU time)"),
    Row("env", "plain_wrapped_steps_per_s", "the same cart-pole, wrapped with 3 norms"),
    Row("env", "plain_wrapped_ratio", "third-party JAX cart-pole wrapped / raw", 0.7, "min"),
    Row("train", "paper_env_steps_per_s", "PPO paper preset env steps/s (auto precision)", 40e3,
        "min"),
    Row("train", "paper_float32_env_steps_per_s", "PPO paper preset env steps/s, float32",
        skip_key="quick_skipped"),
    Row("train", "fast_env_steps_per_s", "PPO fast preset env steps/s", 300e3, "min"),
    Row("train", "paper_all_cores_env_steps_per_s", "PPO paper preset, trial per core, total",
        40e3, "min", _CORES),
    Row("train", "fast_all_cores_env_steps_per_s", "PPO fast preset, trial per core, total",
        300e3, "min", _CORES),
    Row("train", "market_ippo_env_steps_per_s", "IPPO (market) env steps/s",
        skip_key="quick_skipped"),
    Row("train", "shield_over_plain", "PPO fast preset, --shield / without", 0.5, "min"),
    Row("train", "shield_mask_over_step", "  shield's masks / one env step, batch"),
    Row("train", "market_ippo_shield_over_plain", "IPPO market, --shield (joint) / without",
        skip_key="quick_skipped"),
    Row("train", "matmul_gflops", "fp32 matmul GFLOP/s"),
    Row("train", "matmul_bf16_gflops", "bf16 matmul GFLOP/s (f32 sums)"),
    Row("train", "paper_roofline_fraction", "paper preset / its precision's matmul roofline"),
    Row("train", "paper_roofline_env_steps_per_s", "paper preset ceiling at that roofline"),
    Row("train", "fast_roofline_env_steps_per_s", "fast preset ceiling at that roofline"),
    Row("wrappers", "taxi_raw_steps_per_s", "Taxi raw steps/s (CPU time)"),
    Row("wrappers", "taxi_wrapped_steps_per_s", "Taxi + NormWrapper steps/s (5 norms)"),
    Row("wrappers", "taxi_overhead_us", "NormWrapper overhead µs/step, Taxi", 25.0, "max"),
    Row("wrappers", "lake_raw_steps_per_s", "FrozenLake raw steps/s (CPU time)"),
    Row("wrappers", "lake_wrapped_steps_per_s", "FrozenLake + NormWrapper steps/s"),
    Row("wrappers", "lake_overhead_us", "NormWrapper overhead µs/step, FrozenLake", 25.0, "max"),
    Row("wrappers", "taxi_jax_overhead_us", "  the same, backend=jax, Taxi"),
    Row("wrappers", "vector64_raw_steps_per_s", "64 Taxis raw sub-env steps/s"),
    Row("wrappers", "vector64_wrapped_steps_per_s", "64 Taxis + NormVectorWrapper, sub-env/s"),
    Row("wrappers", "vector64_overhead_us", "NormVectorWrapper µs/sub-env step, 64 Taxis", 5.0,
        "max"),
    Row("wrappers", "vector64_jax_overhead_us", "  the same, backend=jax"),
    Row("wrappers", "sb3_raw_steps_per_s", "SB3 PPO raw Taxi env steps/s",
        skip_key="sb3_skipped"),
    Row("wrappers", "sb3_wrapped_steps_per_s", "SB3 PPO wrapped Taxi env steps/s",
        skip_key="sb3_skipped"),
    Row("wrappers", "sb3_wrapped_ratio", "SB3 PPO wrapped / raw Taxi, stop_after_v.", 0.9,
        "min", "sb3_skipped"),
    Row("wrappers", "sb3_restart_ratio", "  the same, restart_after_violation",
        skip_key="sb3_skipped"),
    Row("wrappers", "verify42_wall_s", "normrl verify, 42 steps, wall s", 0.6, "max"),
    Row("wrappers", "verify42_cpu_s", "normrl verify, 42 steps, CPU s"),
    Row("wrappers", "verify_imports_jax", "normrl verify imports JAX (1 yes, 0 no)", 0.0, "max"),
    Row("wrappers", "load_average", "machine load average during these rows"),
    Row("sb3", "env_steps_per_s", "SB3 PPO env steps/s"),
    Row("sb3", "ratio_fast_vs_sb3", "normrl fast / SB3 env steps/s", 30.0, "min"),
)


def add_bench_parser(subparsers) -> None:
    bench = subparsers.add_parser(
        "bench", help="measure normrl's speed on this machine, side by side with its peers",
        description="Every performance figure in one run: the monitor (norm updates/s, cost "
                    "per step against trajectory length, against reelay), the environments, "
                    "PPO training (paper and fast presets, IPPO, the matmul roofline), "
                    "the Gymnasium wrappers' overhead and Stable-Baselines3. Sections whose "
                    "optional packages are missing say so.")
    bench.add_argument("--quick", action="store_true",
                       help="small sizes: a smoke run in under two minutes")
    bench.add_argument("--json", metavar="FILE", help="also write every figure to FILE (JSON)")
    bench.add_argument("--only", nargs="+", choices=sections.SECTIONS, metavar="SECTION",
                       help=f"run only these sections (of {', '.join(sections.SECTIONS)})")
    bench.add_argument("--plot", metavar="PNG",
                       help="draw the monitor's cost per step against T beside the reference's")
    bench.set_defaults(handler=_bench)


def _format(value: float) -> str:
    if value >= 1e6:
        return f"{value / 1e6:,.1f}M"
    if value >= 1e4:
        return f"{value / 1e3:,.0f}k"
    if value >= 100:
        return f"{value:,.0f}"
    return f"{value:.3g}"


def format_table(figures: dict[str, Any]) -> str:
    lines = [f"{'section':8} {'figure':40} {'value':>10} {'goal':>10}", "-" * 80]
    skipped = set()
    for section, key, label, goal, sense, skip_key in _ROWS:
        data = figures.get(section)
        if data is None:
            continue
        why = data.get("skipped") or data.get("error")
        if why:
            if section not in skipped:
                lines.append(f"{section:8} {'(not run)':40} {why}")
                skipped.add(section)
            continue
        value = data.get(key)
        if value is None:
            reason = (skip_key and data.get(skip_key)) or "not measured"
            lines.append(f"{section:8} {label:40} {'-':>10} {'':>10}  {reason}")
            continue
        verdict = ""
        goal_text = ""
        if goal is not None:
            met = value >= goal if sense == "min" else value <= goal
            goal_text = ("≥ " if sense == "min" else "≤ ") + _format(goal)
            verdict = "met" if met else "missed"
        lines.append(f"{section:8} {label:40} {_format(value):>10} {goal_text:>10}  {verdict}")
    return "\n".join(lines)


def _bench(args) -> int:
    sizes = sections.QUICK if args.quick else sections.FULL
    log = lambda line: print(line, file=sys.stderr, flush=True)
    figures = sections.run_bench(sizes, args.only or sections.SECTIONS, log=log)
    if args.plot:
        cost = figures.get("monitor", {}).get("details", {}).get("cost")
        if not cost:
            raise NormrlError("--plot needs the monitor section (drop --only or add monitor)")
        # lazy: the normrl command starts without JAX
        from normrl.bench.cost import plot_cost

        if plot_cost(args.plot, cost["rows"], cost["envs"]) is None:
            raise NormrlError('--plot needs matplotlib: pip install "normrl[plot]"')
    print(format_table(figures))
    if args.json:
        write_json_atomic(args.json, figures)
        log(f"wrote {args.json}")
    failed = [name for name, data in figures.items()
              if isinstance(data, dict) and "error" in data]
    return EXIT_INTERNAL_ERROR if failed else 0  # a section that fails is a bug
