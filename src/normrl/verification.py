"""Offline verification of a recorded trajectory (``normrl verify``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from normrl.monitor import Monitor
from normrl.semantics.reference import FULFILLED, NEUTRAL, STATE_LETTERS, VIOLATED
from normrl.semantics.timeline import Timeline
from normrl.setting import Setting


@dataclass(frozen=True)
class NormReport:
    norm: str
    state: str  # "n", "f" or "v" after the last step
    final: bool
    changes: list[tuple[int, str]]  # (step, state) at step 0 and wherever it changes

    @property
    def since(self) -> int | None:
        return self.changes[-1][0] if self.changes else None


@dataclass(frozen=True)
class VerifyReport:
    adheres: bool
    steps: int
    norms: list[NormReport]

    def to_json(self) -> dict:
        return {"adheres": self.adheres, "steps": self.steps,
                "norms": [{"norm": n.norm, "state": n.state, "final": n.final,
                           "changes": [[step, state] for step, state in n.changes]}
                          for n in self.norms]}


def verify(setting: Setting, timeline: Timeline, finalise: bool = False,
           backend: str = "numpy") -> VerifyReport:
    """Norm states of the whole trajectory with the incremental monitor.

    ``finalise``: closed-world verdicts at the end, every norm still n becomes v.
    ``backend``: ``"numpy"`` (nothing compiles; each run of identical frames costs its steps
    until the monitor's state stops changing) or ``"jax"`` (one ``lax.scan``, compiled once
    per power-of-two length bucket; JAX is imported only then).
    """
    monitor = Monitor(setting.institution, backend=backend)
    masks = setting.masks
    steps = timeline.steps
    if steps and backend == "numpy":
        ns, final = monitor.run_runs(masks, timeline.table, timeline.run_frame,
                                     timeline.run_length)
    elif steps:
        ns, final = monitor.run_indexed(masks, timeline.table, timeline.frame_ids())
        ns, final = np.asarray(ns), np.asarray(final)
    else:
        state = monitor.init(masks)
        ns = np.asarray(state.ns)[None, :0].reshape(0, monitor.num_norms)
        final = np.zeros_like(ns, dtype=bool)
        empty_ns = np.asarray(state.ns)
        empty_final = np.asarray(state.final)

    reports = []
    for n, norm in enumerate(setting.institution.norms):
        if steps:
            column = ns[:, n]
            changed = np.flatnonzero(np.diff(column)) + 1
            points = np.concatenate([[0], changed])
            changes = [(int(t), STATE_LETTERS[column[t]]) for t in points]
            last, is_final = int(column[-1]), bool(final[-1, n])
        else:
            changes, last, is_final = [], int(empty_ns[n]), bool(empty_final[n])
        if finalise and last == NEUTRAL:
            last, is_final = VIOLATED, True
            if steps:
                if changes[-1][0] == steps - 1:
                    changes[-1] = (steps - 1, "v")
                else:
                    changes.append((steps - 1, "v"))
        reports.append(NormReport(str(norm), STATE_LETTERS[last], is_final, changes))
    adheres = all(r.state == STATE_LETTERS[FULFILLED] for r in reports)
    return VerifyReport(adheres, steps, reports)


def summary_line(path: str, report: VerifyReport) -> str:
    """One line for one of several trajectories: its verdict, length and violated norms."""
    steps = f"{report.steps} step" + ("" if report.steps == 1 else "s")
    if report.adheres:
        return f"{path}: adheres ({steps})"
    violated = [f"{n.norm} at step {n.since}" for n in report.norms if n.state == "v"]
    neutral = [n.norm for n in report.norms if n.state == "n"]
    parts = ([f"violated {'; '.join(violated)}"] if violated else []) + (
        [f"neutral {'; '.join(neutral)}"] if neutral else [])
    return f"{path}: does not adhere ({steps}): {', '.join(parts)}"


def format_table(report: VerifyReport) -> str:
    """The readable table ``normrl verify`` prints."""
    names = {"n": "neutral", "f": "fulfilled", "v": "violated"}
    rows = [("norm", "state", "since step", "final")]
    for n in report.norms:
        since = "-" if n.since is None or n.state == "n" else str(n.since)
        rows.append((n.norm, names[n.state], since, "yes" if n.final else "no"))
    widths = [max(len(row[i]) for row in rows) for i in range(4)]
    lines = ["  ".join(cell.ljust(w) for cell, w in zip(row, widths)).rstrip() for row in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    verdict = "adheres" if report.adheres else "does not adhere"
    lines.append("")
    steps = f"{report.steps} step" + ("" if report.steps == 1 else "s")
    lines.append(f"{steps}: the trajectory {verdict} to the institution")
    return "\n".join(lines)
