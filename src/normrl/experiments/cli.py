"""``normrl reproduce``: argparse only (no JAX import until it runs)."""

from __future__ import annotations

import argparse
import dataclasses

from normrl.errors import NormrlError
from normrl.experiments.market import MARKET_SETTINGS
from normrl.experiments.report import write_report
from normrl.experiments.runner import QUICK, Budget, reproduce
from normrl.experiments.table import EXPERIMENTS, SETTINGS



def add_reproduce_parser(subparsers) -> None:
    names = ", ".join(e.name for e in EXPERIMENTS)
    market = " or ".join(MARKET_SETTINGS)
    parser = subparsers.add_parser(
        "reproduce", help="run the paper's experiments and write a report",
        description="Train and evaluate the paper's experiments (and, beyond the paper, the "
                    "randomised grounding and the shield and PPO-Lagrangian settings, which "
                    "keep their own fast preset and 1M steps) into OUT/<setting>/, then write "
                    "OUT/REPORT.md with the paper's "
                    "summary table next to ours and a figure per experiment. Run it again to "
                    "continue an interrupted reproduce: finished settings are skipped, "
                    "interrupted ones resume from their checkpoint.")
    parser.add_argument("experiments", nargs="*", default=["all"], metavar="EXPERIMENT",
                        help=f"all (default: every experiment, {market.replace(' or ', ' and ')} "
                             f"included), {names}, {market} (two agents), or single "
                             "settings: "
                             f"{', '.join(s.name for s in SETTINGS)}")
    parser.add_argument("--seeds", type=int, default=None,
                        help=f"trials per setting (default: {Budget.seeds}; --quick: "
                             f"{QUICK.seeds})")
    parser.add_argument("--steps", type=int, default=None,
                        help="environment steps per trial (default: the paper's 4M, 1M for the "
                             f"safe settings; --quick: {QUICK.steps:,}); caps exp3-B2's 200k "
                             "fine-tuning")
    parser.add_argument("--preset", choices=("paper", "fast"), default=None,
                        help=f"PPO hyper-parameters (default: {Budget.preset}; --quick: "
                             f"{QUICK.preset})")
    parser.add_argument("--episodes", type=int, default=None,
                        help=f"evaluation episodes per trial (default: {Budget.episodes}; "
                             f"--quick: {QUICK.episodes})")
    parser.add_argument("--greedy", action="store_true",
                        help="evaluate argmax actions instead of sampling them")
    parser.add_argument("--out", default="runs/reproduce", help="output directory "
                                                                "(default: runs/reproduce)")
    parser.add_argument("--quick", action="store_true",
                        help="every experiment end to end on a tiny budget (a smoke check)")
    parser.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                        help="progress bars (default: on a terminal)")
    parser.set_defaults(handler=run_reproduce)


def budget_from_args(args: argparse.Namespace) -> Budget:
    budget = QUICK if args.quick else Budget()
    given = {"seeds": args.seeds, "steps": args.steps, "preset": args.preset,
             "episodes": args.episodes}
    budget = dataclasses.replace(budget, **{k: v for k, v in given.items() if v is not None})
    if args.greedy:
        budget = dataclasses.replace(budget, greedy=True)

    for name in ("seeds", "steps", "episodes"):
        value = getattr(budget, name)
        if value is not None and value < 1:
            raise NormrlError(f"--{name} must be at least 1, got {value}")
    return budget


def run_reproduce(args: argparse.Namespace) -> int:
    names, budget = list(args.experiments), budget_from_args(args)
    market = [n for n in MARKET_SETTINGS if n in names or "all" in names]
    for name in market:  # two agents: trained by independent PPO, reported beside the table
        # lazy: the normrl command starts without JAX
        from normrl.experiments.exp5 import run_exp5, setting_config

        names = [n for n in names if n != name]
        config, shared = setting_config(name, budget.preset)
        run_exp5(f"{args.out}/{name}", seeds=budget.seeds, steps=budget.steps or 4_000_000,
                 config=config, shared=shared)
        print(f"reproduce: {name} written to {args.out}/{name}/ (curves.json, summary.json, "
              "exp5.png)")
    if market and not names:  # the report reads exp5 back from OUT/exp5 (its row and figure)
        print(f"reproduce: see {write_report(args.out)}")
        return 0
    done = reproduce(names, args.out, budget, progress=args.progress)
    ran = sorted({d.setting for d in done if d.action in ("train", "resume", "evaluate")})
    print(f"reproduce: {len(ran)} setting(s) run or resumed, the rest kept; "
          f"see {args.out}/REPORT.md")
    return 0
