"""``normrl verify`` on a 10^6-step trajectory: wall time and peak memory, end to end.

A plausible Store trajectory of robby in store-3 (``_common.StoreWalk``: long stretches of
movement on a grid, now and then a pick at a shelf, a payment at the register, the door,
then a new shopping trip) is written as JSON lines to a temporary directory. Then
``normrl verify institutions/store.yaml institutions/store-3.domain.yaml
institutions/store-3.grounding.yaml TRAJECTORY`` runs as a subprocess, several times; the
figures are its wall time (median, min) and its peak resident memory (``ru_maxrss`` of the
child, from ``os.wait4``; ``resource.getrusage(RUSAGE_CHILDREN)`` gives the same maximum).
The same command on the 42-step example shows the fixed cost (start-up, imports, compile).
Finally the stages are timed in this process: reading, the monitor (compile + run), the
report.

    python benchmarks/verify_long.py [--quick] [--json FILE] [--steps N] [--keep DIR]
"""

from __future__ import annotations

import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import _common

TARGET_S = 10.0  # "verifies in seconds"


def verify_command() -> list[str]:
    """The installed ``normrl`` entry point beside this interpreter, else ``python -m``."""
    script = shutil.which("normrl", path=str(Path(sys.executable).parent))
    return [script] if script else [sys.executable, "-m", "normrl.cli"]


def run_verify(command: list[str], out_dir: str) -> dict:
    """One run: wall time, exit status, peak RSS of the child, the last line it printed."""
    out_path = os.path.join(out_dir, "verify.out")
    with open(out_path, "w") as out:
        start = time.perf_counter()
        child = subprocess.Popen(command, stdout=out, stderr=subprocess.STDOUT,
                                 stdin=subprocess.DEVNULL, cwd=_common.ROOT)
        _, status, usage = os.wait4(child.pid, 0)
        wall = time.perf_counter() - start
    child.returncode = os.waitstatus_to_exitcode(status)
    lines = Path(out_path).read_text().strip().splitlines()
    return {"wall_s": wall, "exit": child.returncode, "maxrss_mib": usage.ru_maxrss / 1024,
            "cpu_s": usage.ru_utime + usage.ru_stime, "last_line": lines[-1] if lines else ""}


def write_walk(path: str, steps: int) -> None:
    cache: dict[str, str] = {}
    with open(path, "w", encoding="utf-8") as out:
        for record in _common.StoreWalk(seed=0).records(steps):
            key = repr(record)
            line = cache.get(key)
            if line is None:
                line = cache[key] = json.dumps(record) + "\n"
            out.write(line)


def main(argv=None) -> int:
    p = _common.parser(__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=1_000_000)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--keep", metavar="DIR", help="write the trajectory here and keep it")
    args = p.parse_args(argv)
    if args.quick:
        args.steps, args.repeats = 100_000, 1

    info = _common.machine()
    _common.print_machine(info)
    command = verify_command()
    shown = "normrl" if command[0].endswith("normrl") else "python -m normrl.cli"
    settings = list(_common.SETTING_ARGS)
    figures: dict = {"benchmark": "verify_long", "machine": info, "steps": args.steps,
                     "repeats": args.repeats, "target_s": TARGET_S}

    with tempfile.TemporaryDirectory(prefix="normrl-bench-") as tmp:
        folder = args.keep or tmp
        os.makedirs(folder, exist_ok=True)
        trajectory = os.path.join(folder, f"store-walk-{args.steps}.jsonl")
        start = time.perf_counter()
        write_walk(trajectory, args.steps)
        size = os.path.getsize(trajectory)
        print(f"wrote a {args.steps}-step Store walk: {size / 2**20:.1f} MiB of JSON lines "
              f"in {time.perf_counter() - start:.1f} s (not timed below)")
        figures["trajectory_mib"] = size / 2**20

        small = run_verify([*command, "verify", *settings, "examples/store-robby.jsonl"], tmp)
        runs = [run_verify([*command, "verify", *settings, trajectory], tmp)
                for _ in range(args.repeats)]
        children = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
        for run in runs:
            if run["exit"] not in (0, 1) or f"{args.steps} steps" not in run["last_line"]:
                raise SystemExit(f"normrl verify failed: exit {run['exit']}: {run['last_line']}")
        walls = [r["wall_s"] for r in runs]
        wall = _common.median(walls)
        peak = max(r["maxrss_mib"] for r in runs)
        print(f"$ {shown} verify {' '.join(settings)} TRAJECTORY")
        print(f"  -> {runs[0]['last_line']} (exit {runs[0]['exit']})")
        print(f"  wall {wall:.2f} s (median of {len(runs)}; min {min(walls):.2f}, max "
              f"{max(walls):.2f}), CPU {_common.median([r['cpu_s'] for r in runs]):.2f} s, "
              f"peak RSS {peak:.0f} MiB (getrusage(RUSAGE_CHILDREN).ru_maxrss: "
              f"{children:.0f} MiB)  {'<=' if wall <= TARGET_S else '>'} {TARGET_S:.0f} s")
        print(f"  the 42-step example: wall {small['wall_s']:.2f} s, peak RSS "
              f"{small['maxrss_mib']:.0f} MiB (start-up, imports, compile)")
        figures.update({"command": f"{shown} verify {' '.join(settings)} TRAJECTORY",
                        "runs": runs, "wall_s": wall, "peak_rss_mib": peak,
                        "children_maxrss_mib": children, "example_run": small,
                        "meets_target": wall <= TARGET_S})

        figures["stages_s"] = stages = _stages(trajectory)
        print("  in-process stages: " + ", ".join(f"{k} {v:.2f} s" for k, v in stages.items()
                                                  if k != "runs")
              + f" ({stages['runs']:.0f} runs of identical steps)")
    _common.write_json(args.json, figures)
    return 0


def _stages(trajectory: str) -> dict[str, float]:
    from normrl.semantics.timeline import read_trajectory
    from normrl.verification import format_table, verify

    start = time.perf_counter()  # start-up and imports, in a fresh interpreter
    subprocess.run([sys.executable, "-c", "import normrl.cli, normrl.verification, "
                    "normrl.monitor, jax"], check=True)
    stages = {"start-up + imports": time.perf_counter() - start}
    setting = _common.store_setting()
    setting.masks  # noqa: B018
    start = time.perf_counter()
    timeline = read_trajectory(trajectory, setting.domain, progress=False)
    stages["read"] = time.perf_counter() - start
    start = time.perf_counter()
    report = verify(setting, timeline)
    stages["verify (compile + run)"] = time.perf_counter() - start
    start = time.perf_counter()
    report = verify(setting, timeline)
    stages["verify again (compiled)"] = time.perf_counter() - start
    format_table(report)
    stages["runs"] = float(len(timeline.run_frame))
    return stages


if __name__ == "__main__":
    sys.exit(main())
