"""What the benchmark scripts share beyond :mod:`normrl.bench`: argument parsing, printing
the machine, ``--json`` output. Run the scripts from the repository root."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from normrl._io import write_json_atomic
from normrl.bench.common import (  # noqa: F401 - the scripts' shared vocabulary
    StoreWalk,
    battery_and_drill_masks,
    describe_machine,
    machine,
    median,
    random_frames,
    reference_norms,
    store_setting,
    store_walk_frames,
    timed,
)

ROOT = Path(__file__).resolve().parent.parent
SETTING_ARGS = ("institutions/store.yaml", "institutions/store-3.domain.yaml",
                "institutions/store-3.grounding.yaml")  # as written in docs/benchmarks.md


def parser(description: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--quick", action="store_true", help="a fast smoke version (smaller sizes)")
    p.add_argument("--json", metavar="FILE", help="also write the figures as JSON to FILE")
    return p


def print_machine(info: dict) -> None:
    print(describe_machine(info))


def write_json(path: str | None, figures: dict) -> None:
    if path:
        write_json_atomic(path, figures)
        print(f"wrote {path}", file=sys.stderr)
