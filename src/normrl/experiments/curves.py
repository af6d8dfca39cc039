"""Training adherence read from ``metrics.csv``, corrected for two artefacts of the rows.

1. Until every environment has run ``max_steps`` steps, the only finished episodes are those
   that ended early, and with the adherence reward those are the adherent ones: the rate is
   biased towards 1 (a policy adhering in 10% of its episodes can log 1.0 in its first row).
   Rows before ``num_envs x max_steps`` steps are not used.
2. A row covers ``log_every`` updates and may count a single finished episode, so one row is
   too noisy to decide "reached 90%". Rates are pooled over the trailing rows that together
   finish at least ``num_envs`` episodes.
"""

from __future__ import annotations

from collections import deque
from pathlib import Path
from typing import Any


def unbiased_from(config: dict[str, Any]) -> int:
    return int(config["num_envs"]) * int(config["max_steps"])


def pooled(rows: list[dict[str, float]], seed: int, enough: int,
           start: int = 0) -> list[dict[str, float]]:
    """One trial's rows from ``start`` steps on, each with the episode-weighted adherence
    rate and episode return of the trailing rows that finish at least ``enough`` episodes
    (rows before enough episodes have finished are dropped)."""
    window: deque[tuple[float, float, float]] = deque()  # episodes, adherent, return sum
    totals = [0.0, 0.0, 0.0]
    points = []
    for row in rows:
        if int(row["seed"]) != seed or row["env_steps"] < start:
            continue
        n = row["episodes"]
        window.append((n, n * row["adherence_rate"], n * row["episode_return"]))
        totals = [t + v for t, v in zip(totals, window[-1])]
        while len(window) > 1 and totals[0] - window[0][0] >= enough:
            totals = [t - v for t, v in zip(totals, window.popleft())]
        if totals[0] >= enough and totals[0] > 0:
            points.append({"seed": float(seed), "env_steps": row["env_steps"],
                           "adherence_rate": totals[1] / totals[0],
                           "episode_return": totals[2] / totals[0]})
    return points


def trial_curves(directory: Path, summary: dict[str, Any],
                 unbiased: bool = True) -> list[list[dict[str, float]]]:
    """Per trial, its pooled rows (from :func:`unbiased_from` on unless ``unbiased`` is
    False, as for the figures, whose captions say so)."""
    from normrl.train.metrics import read_metrics

    path = directory / "metrics.csv"
    if not path.exists():
        return []
    rows = read_metrics(path)
    config = summary["config"]
    start = unbiased_from(config) if unbiased else 0
    return [pooled(rows, seed, int(config["num_envs"]), start)
            for seed in range(int(config["seeds"]))]


def steps_to(curve: list[dict[str, float]], threshold: float) -> int | None:
    return next((int(r["env_steps"]) for r in curve if r["adherence_rate"] >= threshold), None)


def final(curve: list[dict[str, float]]) -> float | None:
    return curve[-1]["adherence_rate"] if curve else None
