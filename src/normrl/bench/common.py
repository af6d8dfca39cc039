"""What every benchmark section shares: the Store setting, frame generators, a plausible
Store walk, timing and the machine's description."""

from __future__ import annotations

import datetime
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, ClassVar

import jax
import jax.numpy as jnp
import numpy as np

from normrl import load_setting
from normrl.grounding import GroundingMasks
from normrl.semantics.reference import GroundedTriple
from normrl.semantics.timeline import frame_from_atoms

_INSTITUTIONS = Path(__file__).resolve().parents[1] / "institutions"
STORE_FILES = ("store.yaml", "store-3.domain.yaml", "store-3.grounding.yaml")


def store_setting():
    """The 5-norm Store institution grounded into the 3-item store (the package's files)."""
    return load_setting(*(_INSTITUTIONS / name for name in STORE_FILES))


def battery_and_drill_masks(setting, batch: int):
    """Grounding masks for a batch: the first half with Goods=battery, the second Goods=drill."""
    battery = setting.masks
    drill = setting.regrounded(setting.grounding.replace(arts={"Goods": "drill"})).masks
    half = batch // 2
    return GroundingMasks(*(jnp.asarray(np.concatenate([np.repeat(a[None], half, 0),
                                                        np.repeat(b[None], batch - half, 0)]))
                            for a, b in zip(battery, drill)))


def random_frames(key, steps: int, batch: int, agents: int, behaviors: int, objects: int):
    """Random frames ``class -> bool[steps, batch, ...]`` generated on the device: each agent
    performs one behavior per step, which uses one random object; ``at`` is random."""
    @jax.jit
    def generate(key):
        k_beh, k_obj, k_at = jax.random.split(key, 3)
        behavior = jax.random.randint(k_beh, (steps, batch, agents), 0, behaviors)
        active = jax.nn.one_hot(behavior, behaviors, dtype=jnp.bool_)
        obj = jax.random.randint(k_obj, (steps, batch, agents, behaviors), 0, objects)
        used = active[..., None] & jax.nn.one_hot(obj, objects, dtype=jnp.bool_)
        at = jax.random.bernoulli(k_at, 0.3, (steps, batch, agents, objects))
        return {"active": active, "used": used, "at": at}

    return jax.block_until_ready(generate(key))


class StoreWalk:
    """A plausible Store trajectory for robby in store-3: long stretches of movement on a
    grid, and now and then a pick at a shelf, a payment at the register, the door.

    ``records(n)`` yields the JSON objects of the trajectory lines (classes listing their
    true atoms, as ``normrl verify`` reads them)."""

    SIZE = 12
    PLACES: ClassVar[dict[str, tuple[int, int]]] = {"battery": (2, 3), "drill": (2, 8), "ax": (6, 5), "register": (9, 2),
              "door": (11, 6)}
    MOVES: ClassVar[dict[str, tuple[int, int]]] = {"forward": (1, 0), "backward": (-1, 0), "left": (0, -1), "right": (0, 1)}

    def __init__(self, seed: int = 0):
        self.rng = np.random.default_rng(seed)

    def records(self, steps: int):
        rng = self.rng
        names = list(self.MOVES)
        pos = (0, 0)
        has: list[str] = []
        paid = False
        goal = "battery"
        direction = "forward"
        for _ in range(steps):
            here = [o for o, p in self.PLACES.items() if p == pos]
            near = [o for o, p in self.PLACES.items()
                    if abs(p[0] - pos[0]) + abs(p[1] - pos[1]) == 1]
            record: dict[str, list[list[str]]] = {}
            behavior = None
            used: list[list[str]] = []
            if here and rng.random() < 0.5:
                place = here[0]
                if place == goal and place not in has:
                    behavior = "pick"
                    used = [["robby", "pick", place]]
                    has.append(place)
                elif place == "register" and has and not paid:
                    behavior = "transfer"
                    used = [["robby", "transfer", "register"]]
                    paid = True
                elif place == "door" and (paid or rng.random() < 0.05):
                    behavior = "open_door"
                    has, paid = [], False  # out of the store: a new shopping trip starts
                    goal = "drill" if goal == "battery" else "battery"
            if behavior is None:
                if rng.random() < 0.02:
                    behavior = "wait"
                else:
                    if rng.random() < 0.15:  # mostly keep going, sometimes turn
                        direction = names[rng.integers(4)]
                    dr, dc = self.MOVES[direction]
                    nxt = (pos[0] + dr, pos[1] + dc)
                    if not (0 <= nxt[0] < self.SIZE and 0 <= nxt[1] < self.SIZE):
                        direction = names[rng.integers(4)]
                        dr, dc = self.MOVES[direction]
                        nxt = (min(max(pos[0] + dr, 0), self.SIZE - 1),
                               min(max(pos[1] + dc, 0), self.SIZE - 1))
                    behavior = direction
                    pos = nxt
                    here = [o for o, p in self.PLACES.items() if p == pos]
                    near = [o for o, p in self.PLACES.items()
                            if abs(p[0] - pos[0]) + abs(p[1] - pos[1]) == 1]
            record["active"] = [["robby", behavior]]
            if used:
                record["used"] = used
            if here:
                record["at"] = [["robby", o] for o in here]
            if has:
                record["has"] = [["robby", o] for o in has]
            if near:
                record["near"] = [["robby", o] for o in near]
            yield record


def store_walk_frames(setting, steps: int, seed: int = 0) -> list[dict[str, np.ndarray]]:
    """:class:`StoreWalk` as a list of frames (class -> bool array), for the reference."""
    return [frame_from_atoms(setting.domain, r) for r in StoreWalk(seed).records(steps)]


def timed(fn: Callable[[], object], repeats: int) -> list[float]:
    """Wall times (s) of ``repeats`` calls of ``fn`` (which must block until done)."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return times


def median(values) -> float:
    return float(statistics.median(values))


def machine() -> dict[str, Any]:
    """The figures' context: CPU model, cores, versions, XLA flags, date."""
    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    info: dict[str, Any] = {"cpu": cpu, "cpus": os.cpu_count(), "cores": os.cpu_count(),
                            "python": platform.python_version(), "numpy": np.__version__,
                            "date": datetime.date.today().isoformat()}
    try:
        info["jax"] = jax.__version__
        info["device"] = info["backend"] = jax.default_backend()
    except ImportError:
        pass
    info["XLA_FLAGS"] = os.environ.get("XLA_FLAGS", "")
    return info


def describe_machine(info: dict[str, Any]) -> str:
    return (f"machine: {info['cpu']}, {info['cores']} cores, backend {info.get('backend')}, "
            f"jax {info.get('jax')}, numpy {info['numpy']}, python {info['python']}, "
            f"{info['date']}" + (f", XLA_FLAGS={info['XLA_FLAGS']}" if info["XLA_FLAGS"] else ""))


def reference_norms(monitor, masks) -> list:
    """The institution's norms as :func:`~normrl.semantics.reference.evaluate_prefixes` takes
    them, read off one environment's grounding masks (numpy arrays)."""
    role, act, target = (np.asarray(m) for m in masks)
    norms = []
    for norm, index in zip(monitor.institution.norms, monitor.index):
        triples = [GroundedTriple(tuple(np.flatnonzero(role[r]).tolist()),
                                  tuple(np.flatnonzero(act[k]).tolist()),
                                  tuple(np.flatnonzero(target[m]).tolist()))
                   for r, k, m in index]
        norms.append((norm.qualifier, triples))
    return norms


def in_tree(src: str, code: str) -> dict[str, Any]:
    """The JSON object ``code`` prints last, run by a child interpreter that imports normrl
    from the source tree ``src`` (another checkout's ``src``), for before/after comparisons."""
    env = dict(os.environ, PYTHONPATH=src)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         cwd=src)
    if out.returncode:
        tail = "\n".join(out.stderr.strip().splitlines()[-5:])
        raise RuntimeError(f"the child run in {src} failed (exit {out.returncode}):\n{tail}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def alternate_trees(before_src: str, code: str, rounds: int) -> dict[str, list[dict[str, Any]]]:
    """``code``'s JSON objects from ``rounds`` child processes of ``before_src`` and of this
    checkout each, alternating (before, after, before, ...) so that a shared machine's load
    falls on both alike: ``{"before": [...], "after": [...]}`` in run order."""
    after_src = str(Path(__file__).resolve().parents[2])
    runs: dict[str, list[dict[str, Any]]] = {"before": [], "after": []}
    for _ in range(rounds):
        for side, src in (("before", before_src), ("after", after_src)):
            runs[side].append(in_tree(src, code))
    return runs
