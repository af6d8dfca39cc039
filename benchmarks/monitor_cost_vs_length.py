"""Cost per step against trajectory length: the monitor (O(1) a step) beside the reference
evaluator re-evaluating the whole prefix at every step (O(t) a step).

The measurement is :mod:`normrl.bench.cost` (its docstring says how); this script pins
itself to one core first (``--no-pin`` not to).

    python benchmarks/monitor_cost_vs_length.py [--quick] [--json FILE] [--plot PNG]

The plot (default docs/img/monitor_cost.png; none with --quick) is written only when
matplotlib is importable.
"""

from __future__ import annotations

import os
import sys

import _common


def main(argv=None) -> int:
    p = _common.parser(__doc__.splitlines()[0])
    p.add_argument("--envs", type=int, default=4096)
    p.add_argument("--lengths", default="10,50,200,1000,2000",
                   help="comma-separated T values (the first and the last give the ratio)")
    p.add_argument("--rounds", type=int, default=11)
    p.add_argument("--pool", type=int, default=16, help="distinct batch frames cycled through")
    p.add_argument("--plot", metavar="PNG",
                   help="where to save the plot ('' for none; default docs/img/monitor_cost.png, "
                        "none with --quick)")
    p.add_argument("--no-pin", dest="pin", action="store_false",
                   help="do not pin the process to one core")
    args = p.parse_args(argv)
    if args.plot is None:
        args.plot = "" if args.quick else str(_common.ROOT / "docs" / "img" / "monitor_cost.png")
    lengths = sorted(int(x) for x in args.lengths.split(","))
    if args.quick:
        args.envs, args.rounds, lengths = 1024, 5, [10, 50, 200]
    pinned = None
    if args.pin and hasattr(os, "sched_setaffinity"):  # before JAX starts its threads
        pinned = max(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {pinned})

    from normrl.bench.cost import cost_vs_length, plot_cost

    info = _common.machine()
    info["pinned_core"] = pinned
    _common.print_machine(info)
    figures = cost_vs_length(args.envs, lengths, args.rounds, args.pool)
    first, last = lengths[0], lengths[-1]
    growth = figures["cost_ratio"]
    verdict = "<=" if figures["meets_target"] else ">"
    print(f"monitor cost per step, T={last} / T={first}: {growth:.3f} ({verdict} "
          f"{figures['max_ratio']}; largest / smallest over all T "
          f"{figures['monitor_spread_max_min']:.3f}; from medians "
          f"{figures['monitor_growth_median']:.3f}); reference: "
          f"{figures['reference_growth_last_first']:.0f}x")
    print(f"evaluate_prefixes over the {last}-step walk: {figures['evaluate_prefixes_s']:.2f} s; "
          f"the monitor on one environment, same walk: "
          f"{figures['single_env_monitor_call_s'] * 1e3:.2f} ms a call; states equal on every "
          "prefix")
    figures = {"benchmark": "monitor_cost_vs_length", "machine": info, **figures}
    if args.plot:
        figures["plot"] = plot_cost(args.plot, figures["rows"], args.envs)
        print(f"wrote {args.plot}", file=sys.stderr)
    _common.write_json(args.json, figures)
    return 0  # the verdict is printed; timings never fail the script


if __name__ == "__main__":
    sys.exit(main())
