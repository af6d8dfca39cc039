"""Run one benchmark function in a child process pinned to one core.

Pinning has to happen before JAX starts its threads, and only a new process gets a fresh
thread pool, so the child is a new interpreter running :func:`main` with ``CORE
MODULE:FUNCTION KWARGS_JSON OUT_JSON``, that pins itself before it imports JAX (a
``preexec_fn`` would run Python between fork and exec of a multithreaded parent). The
function's figures come back as JSON: kwargs and figures are plain data, nothing is
unpickled."""

from __future__ import annotations

import importlib
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

from normrl._io import write_json_atomic
from normrl.train.devices import FLAG

# ``-m normrl.bench.pinned`` would run this module a second time: its package imports it
CHILD = "import sys; from normrl.bench.pinned import main; sys.exit(main(sys.argv[1:]))"


def run_pinned(target: str, kwargs: dict[str, Any], pin: bool = True,
               timeout: float = 900) -> dict[str, Any]:
    """``target`` is ``"module:function"``; its ``log`` lines are echoed here."""
    core = max(os.sched_getaffinity(0)) if pin and hasattr(os, "sched_setaffinity") else -1
    environ = dict(os.environ)
    if core >= 0:  # one core, one device: the parent's one-device-per-core flag would split
        environ["XLA_FLAGS"] = " ".join(  # the child's batch over devices sharing that core
            f for f in environ.get("XLA_FLAGS", "").split() if not f.startswith(FLAG))
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "figures.json"
        subprocess.run([sys.executable, "-c", CHILD, str(core), target, json.dumps(kwargs),
                        str(out)], check=True, timeout=timeout, env=environ)
        figures = json.loads(out.read_text())
    figures["pinned_core"] = core if core >= 0 else None
    return figures


def main(argv: list[str]) -> int:
    core, target, kwargs, out = argv
    if int(core) >= 0:
        os.sched_setaffinity(0, {int(core)})
    module, function = target.split(":")
    fn = getattr(importlib.import_module(module), function)
    figures = fn(**json.loads(kwargs), log=lambda line: print(line, flush=True))
    write_json_atomic(out, figures)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
