"""Mutate the shipped input files and count how normrl's loaders take them.

    python benchmarks/fuzz_inputs.py [--inputs 20000] [--checkpoints 10000] [--seed 0]
                                     [--timeout 5] [--json FILE] [--examples 5]

Kinds: institution, domain, grounding and setting files (the shipped YAML under
institutions/ and examples/taxi/), a trajectory (examples/store-robby.jsonl) and a training
checkpoint (a small one written here with a real run's header). Each input is the shipped
file after one to four random mutations (bytes flipped, inserted or deleted, lines
duplicated, swapped or spliced from another file, names misspelt, YAML and JSON tokens
dropped in), or one of a fixed list of edge cases (anchors and aliases, deep nesting, alias
bombs, an empty norm list, invalid UTF-8, files near 1 MB); checkpoints also get damaged zip
and ``.npy`` headers, and hand-edited JSON headers written with a valid CRC.

Each input runs through the real loader in a worker process and is counted as:

- accepted: it loaded (a checkpoint: and equals the original, unless it was hand-edited);
- clean error: a :class:`NormrlError` of one line naming the file (``unlocated`` counts those
  of text files without a line number);
- crash: any other exception, or an error of several lines or naming no file;
- hang: no answer within ``--timeout`` seconds (the worker is killed and restarted);
- silently different: a checkpoint with damaged bytes that loaded but differs from the
  original.

Exit status 1 if there is any crash, hang or silently different load. The worker of the
text kinds runs under a 1 GiB address-space limit, so an input that would grow memory
without bound shows up as a crash (MemoryError) rather than filling the machine.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import random
import sys
import tempfile
import time
import traceback
from collections import Counter
from pathlib import Path

from _fuzz_cases import (ROOT, SETTINGS, SHIPPED, checkpoint_bytes, checkpoint_inputs,
                         checkpoint_original, is_key, text_inputs)

MEMORY_LIMIT = 2**30


# --------------------------------------------------------------------------------------------
# the worker: one input at a time through the real loaders

def _worker(connection, kinds: str) -> None:
    if kinds == "text":
        try:
            import resource

            resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))
        except (ImportError, ValueError, OSError):
            pass
    directory = Path(tempfile.mkdtemp(prefix="normrl-fuzz-"))
    state: dict = {}
    while True:
        try:
            job = connection.recv()
        except EOFError:
            return
        if job is None:
            return
        kind, name, data, edited = job
        path = directory / name
        path.write_bytes(data)
        connection.send(_classify(kind, path, edited, state))
        path.unlink()


def _classify(kind: str, path: Path, edited: bool, state: dict) -> tuple[str, str]:
    from normrl.errors import NormrlError

    try:
        same = _load(kind, path, state)
    except NormrlError as exc:
        text = str(exc)
        # an error may rightly point into a shipped file the mutated one is loaded with
        named = [str(f) for f in _files(kind, path) if str(f) in text]
        if "\n" in text or "\r" in text or not named:
            return "crash", f"{type(exc).__name__} not one line naming the file: {text[:300]!r}"
        located = kind == "checkpoint" or any(
            text.startswith(f"{name}:") and text[len(name) + 1:].split(":", 1)[0].isdigit()
            for name in named)
        return ("clean" if located else "unlocated"), text.replace(str(path), path.name)
    except BaseException as exc:  # noqa: BLE001 - what the fuzzer is here to find
        frame = traceback.extract_tb(exc.__traceback__)[-1]
        where = f"{Path(frame.filename).name}:{frame.lineno}"
        return "crash", f"{type(exc).__name__} at {where}: {str(exc)[:300]}"
    if same is False:
        return ("edited" if edited else "silent"), "loaded, and differs from the original"
    return "accepted", ""


def _files(kind: str, path: Path) -> list[Path]:
    """The files an input of ``kind`` is loaded with: the mutated one first."""
    stem = path.name.split("~", 1)[1]
    if kind == "institution":
        triple = next(t for t in SETTINGS if t[0] == stem)
        return [path, SHIPPED / triple[1], SHIPPED / triple[2]]
    if kind == "grounding":
        triple = next(t for t in SETTINGS if t[2] == stem)
        return [SHIPPED / triple[0], SHIPPED / triple[1], path]
    if kind == "setting" and stem == "ride.yaml":
        return [path, ROOT / "examples" / "taxi" / "taxi.domain.yaml"]
    return [path]


def _load(kind: str, path: Path, state: dict) -> bool | None:
    """Load ``path`` as ``kind``; for a checkpoint, whether it equals the original."""
    if kind == "checkpoint":
        return _load_checkpoint(path, state)
    from normrl.domain import load_domain
    from normrl.institution.loader import load_institution
    from normrl.semantics.timeline import read_trajectory
    from normrl.setting import load_setting

    files = _files(kind, path)
    if kind == "institution":
        load_institution(path)
        load_setting(*files)
    elif kind == "domain":
        load_domain(path)
    elif kind in ("grounding", "setting"):
        load_setting(*files)
    else:
        if "domain" not in state:
            state["domain"] = load_domain(SHIPPED / "store-3.domain.yaml")
        read_trajectory(path, state["domain"], progress=False)
    return None


def _load_checkpoint(path: Path, state: dict) -> bool:
    import numpy as np

    from normrl.train.checkpoint import load_checkpoint, read_header

    if "template" not in state:
        state["template"], state["original"], state["header"] = checkpoint_original()
    header = read_header(path)
    tree, loaded_header = load_checkpoint(path, state["template"], schema=True)
    import jax

    leaves = [np.asarray(jax.random.key_data(x) if is_key(x) else x)
              for x in jax.tree.leaves(tree)]
    return (header == state["header"] == loaded_header
            and len(leaves) == len(state["original"])
            and all(a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()
                    for a, b in zip(leaves, state["original"])))


# --------------------------------------------------------------------------------------------
# running

class Pool:
    """One worker process; a job that takes longer than ``timeout`` kills and replaces it."""

    def __init__(self, kinds: str, timeout: float):
        self.kinds, self.timeout = kinds, timeout
        self.context = multiprocessing.get_context("spawn")
        self._start()

    def _start(self) -> None:
        self.connection, child = self.context.Pipe()
        self.process = self.context.Process(target=_worker, args=(child, self.kinds), daemon=True)
        self.process.start()
        child.close()

    def run(self, job, timeout: float | None = None) -> tuple[str, str, float]:
        start = time.perf_counter()
        self.connection.send(job)
        if self.connection.poll(timeout or self.timeout):
            try:
                outcome, detail = self.connection.recv()
                return outcome, detail, time.perf_counter() - start
            except EOFError:
                pass
        else:
            self.process.kill()
            self.process.join()
            self._start()
            return "hang", f"no answer in {self.timeout:g} s", time.perf_counter() - start
        self.process.join()  # the worker died (a signal, or the memory limit in C code)
        code = self.process.exitcode
        self._start()
        return "crash", f"the worker died (exit {code})", time.perf_counter() - start

    def close(self) -> None:
        try:
            self.connection.send(None)
        except OSError:
            pass
        self.process.join(5)
        if self.process.is_alive():
            self.process.kill()


def fuzz(inputs: int = 20000, checkpoints: int = 10000, seed: int = 0, timeout: float = 5.0,
         examples: int = 5, log=None) -> dict:
    """Run the fuzzer; returns the counts (overall and per kind), the slowest input and a
    few examples of each outcome."""
    rng = random.Random(seed)
    counts: dict[str, Counter] = {}
    samples: dict[str, list[str]] = {}
    slowest = (0.0, "")

    def record(kind: str, outcome: str, detail: str, seconds: float, name: str) -> None:
        nonlocal slowest
        counts.setdefault(kind, Counter())[outcome] += 1
        if outcome != "accepted" and len(samples.setdefault(outcome, [])) < examples:
            samples[outcome].append(f"{kind} {name}: {detail}")
        if seconds > slowest[0]:
            slowest = (seconds, f"{kind} {name}")

    started = time.perf_counter()
    if inputs:
        pool = Pool("text", timeout)
        try:
            pool.run(("domain", "warm~x", b"{}", False), timeout=120)  # imports, off the clock
            for number, (kind, name, data) in enumerate(text_inputs(inputs, rng), start=1):
                outcome, detail, seconds = pool.run((kind, f"{number:06d}~{name}", data, False))
                record(kind, outcome, detail, seconds, f"#{number} ({name}, {len(data):,} bytes)")
                if log and number % 1000 == 0:
                    log(f"{number:,} text inputs, {time.perf_counter() - started:.0f} s")
        finally:
            pool.close()
    if checkpoints:
        original = checkpoint_bytes()
        pool = Pool("checkpoint", timeout)
        try:
            pool.run(("checkpoint", "warm~checkpoint.npz", original, False), timeout=300)
            jobs = checkpoint_inputs(checkpoints, rng, original)
            for number, (data, edited) in enumerate(jobs, start=1):
                outcome, detail, seconds = pool.run(
                    ("checkpoint", f"{number:06d}~checkpoint.npz", data, edited))
                record("checkpoint", outcome, detail, seconds, f"#{number}")
                if log and number % 1000 == 0:
                    log(f"{number:,} checkpoints, {time.perf_counter() - started:.0f} s")
        finally:
            pool.close()
    total = sum(counts.values(), Counter())
    return {"inputs": inputs, "checkpoints": checkpoints, "seed": seed, "timeout_s": timeout,
            "total": dict(total), "by_kind": {k: dict(v) for k, v in counts.items()},
            "slowest_s": round(slowest[0], 3), "slowest": slowest[1],
            "wall_s": round(time.perf_counter() - started, 1), "examples": samples}


def failures(result: dict) -> int:
    return sum(result["total"].get(k, 0) for k in ("crash", "hang", "silent"))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--inputs", type=int, default=20000, help="text inputs (default 20000)")
    parser.add_argument("--checkpoints", type=int, default=10000,
                        help="damaged checkpoints (default 10000)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--timeout", type=float, default=5.0, help="seconds before a hang")
    parser.add_argument("--examples", type=int, default=5, help="examples kept per outcome")
    parser.add_argument("--json", metavar="FILE", help="also write the result as JSON")
    args = parser.parse_args(argv)
    log = lambda line: print(line, file=sys.stderr, flush=True)  # noqa: E731
    result = fuzz(args.inputs, args.checkpoints, args.seed, args.timeout, args.examples, log)
    print(f"{'kind':12} {'accepted':>9} {'clean':>7} {'unlocated':>9} {'edited':>7} "
          f"{'crash':>6} {'hang':>5} {'silent':>6}")
    for kind, c in [*result["by_kind"].items(), ("all", result["total"])]:
        print(f"{kind:12} {c.get('accepted', 0):9,} {c.get('clean', 0):7,} "
              f"{c.get('unlocated', 0):9,} {c.get('edited', 0):7,} {c.get('crash', 0):6,} "
              f"{c.get('hang', 0):5,} {c.get('silent', 0):6,}")
    print(f"slowest input: {result['slowest_s']} s ({result['slowest']}); "
          f"wall {result['wall_s']} s")
    for outcome, lines in result["examples"].items():
        print(f"{outcome}:")
        for line in lines:
            print(f"  {line}")
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    return 1 if failures(result) else 0


if __name__ == "__main__":
    sys.exit(main())
