"""Monitor against reference on at least 10^6 random prefixes, on both backends (JAX and
NumPy); prints the mismatch count of each.

    python benchmarks/property_mismatches.py [--prefixes 1000000] [--seed 0] [--json FILE]
                                             [--backends jax numpy]

Random institutions over every registered qualifier (the docs' neverAt included), random
admissible groundings (1-3 agents, several behaviors and objects per act and art) and random
trajectories of up to 50 steps, as in tests/semantics/test_property.py. Every case runs on
every backend named. Exit status 1 if any prefix disagrees on any backend.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
import time
from pathlib import Path

import numpy as np

import normrl
from normrl.testing import NumpyChooser, mismatches, random_case

ROOT = Path(__file__).resolve().parent.parent


def register_example_qualifier() -> None:
    spec = importlib.util.spec_from_file_location("never_at", ROOT / "examples" / "never_at.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    normrl.register_qualifier(module.NEVER_AT, replace=True)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--prefixes", type=int, default=1_000_000)
    parser.add_argument("--max-norms", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", type=Path, help="also write the figures to this file")
    parser.add_argument("--backends", nargs="+", choices=("jax", "numpy"),
                        default=["jax", "numpy"], help="the monitor's backends to check")
    args = parser.parse_args()

    register_example_qualifier()
    qualifiers = list(normrl.registered_qualifiers().values())
    choose = NumpyChooser(np.random.default_rng(args.seed))
    prefixes = cases = norm_prefixes = 0
    problems: list[str] = []
    by_backend = {b: 0 for b in args.backends}
    start = time.perf_counter()
    from tqdm import tqdm

    with tqdm(total=args.prefixes, unit="prefix", disable=None) as bar:
        while prefixes < args.prefixes:
            case = random_case(choose, qualifiers, max_norms=args.max_norms)
            found = mismatches(case, backends=args.backends)  # the reference evaluated once
            for backend in args.backends:
                by_backend[backend] += any(f" {backend} monitor" in p for p in found)
            if found and len(problems) < 5:
                problems.append("\n".join(found[:3]) + "\n" + case.describe())
            cases += 1
            prefixes += len(case.frames)
            norm_prefixes += len(case.frames) * len(case.institution.norms)
            bar.update(len(case.frames))
            if found:
                problems.append("")
    seconds = time.perf_counter() - start
    count = sum(1 for p in problems if p == "")
    result = {"prefixes": prefixes, "norm_prefixes": norm_prefixes, "cases": cases,
              "qualifiers": sorted(q.name for q in qualifiers), "mismatching_cases": count,
              "backends": args.backends, "mismatching_cases_by_backend": by_backend,
              "seconds": round(seconds, 1)}
    print(json.dumps(result, indent=2))
    for problem in problems:
        if problem:
            print(problem, file=sys.stderr)
    if args.json:
        args.json.write_text(json.dumps(result, indent=2) + "\n")
    return 1 if count else 0


if __name__ == "__main__":
    sys.exit(main())
