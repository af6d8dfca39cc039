"""Metric rows: CSV (one row per seed and logging step) and TensorBoard scalars with
ML-Agents style tags."""

from __future__ import annotations

import csv
import warnings
from collections import deque
from pathlib import Path

import numpy as np

from normrl.errors import NormrlError, NormrlWarning
from normrl.train.tensorboard import SummaryWriter

BASE_COLUMNS = ("seed", "update", "env_steps", "episodes", "episode_return", "episode_length",
                "adherence_rate", "entropy", "policy_loss", "value_loss", "approx_kl",
                "steps_per_second")
TAGS = {"episode_return": "Environment/Cumulative Reward",
        "episode_length": "Environment/Episode Length",
        "adherence_rate": "Norms/Adherence Rate",
        "entropy": "Policy/Entropy", "policy_loss": "Losses/Policy Loss",
        "value_loss": "Losses/Value Loss", "approx_kl": "Policy/Approx KL",
        "steps_per_second": "Performance/Steps per Second"}
POOLED_EPISODES_99 = 1000  # episodes behind a "reached 99 %" (summary steps_to_99)


def columns(norm_names: list[str]) -> list[str]:
    extra = []
    for i in range(len(norm_names)):
        extra += [f"norm{i}_fulfilled", f"norm{i}_violated"]
    return list(BASE_COLUMNS) + extra


def aggregate(metrics: dict, seed: int) -> dict[str, float]:
    """One row for one seed from a chunk of updates: episode statistics weighted by the
    number of episodes each update completed, losses averaged."""
    episodes = np.asarray(metrics["episodes"][seed], dtype=np.float64)
    total = episodes.sum()
    weights = episodes / total if total > 0 else np.full_like(episodes, 1.0 / len(episodes))
    row = {"episodes": float(total)}
    for key in ("episode_return", "episode_length", "adherence_rate"):
        row[key] = float(np.dot(weights, np.asarray(metrics[key][seed])))
    for key in ("norm_fulfilled", "norm_violated"):
        row[key] = np.asarray(metrics[key][seed]).T @ weights  # [N]
    for key in ("entropy", "policy_loss", "value_loss", "approx_kl"):
        row[key] = float(np.mean(np.asarray(metrics[key][seed])))
    return row


class MetricsWriter:
    """Appends rows to ``out/metrics.csv``, which it starts with the header and ``kept`` (the
    rows a resumed run keeps, see :func:`rows_to_keep`), written atomically."""

    def __init__(self, out: Path, norm_names: list[str], seeds: int,
                 kept: list[dict[str, str]] = ()):
        self.norm_names = norm_names
        self.path = out / "metrics.csv"
        self.columns = columns(norm_names)
        tmp = self.path.with_suffix(".csv.tmp")
        with open(tmp, "w", newline="") as handle:
            writer = csv.DictWriter(handle, self.columns)
            writer.writeheader()
            writer.writerows(kept)
        tmp.replace(self.path)
        self.writers = [SummaryWriter(out / "tensorboard" / f"seed_{s}") for s in range(seeds)]

    def write(self, seed: int, update: int, env_steps: int, row: dict, steps_per_second: float):
        flat = {"seed": seed, "update": update, "env_steps": env_steps,
                "steps_per_second": round(steps_per_second, 1)}
        flat.update({k: v for k, v in row.items() if k not in ("norm_fulfilled", "norm_violated")})
        for i in range(len(self.norm_names)):
            flat[f"norm{i}_fulfilled"] = float(row["norm_fulfilled"][i])
            flat[f"norm{i}_violated"] = float(row["norm_violated"][i])
        with open(self.path, "a", newline="") as handle:
            csv.DictWriter(handle, self.columns).writerow(
                {k: _fmt(flat[k]) for k in self.columns})
        scalars = {tag: flat[key] for key, tag in TAGS.items()}
        for i, name in enumerate(self.norm_names):
            scalars[f"Norms/{name}/fulfilled"] = flat[f"norm{i}_fulfilled"]
            scalars[f"Norms/{name}/violated"] = flat[f"norm{i}_violated"]
        self.writers[seed].scalars(env_steps, scalars)

    def close(self) -> None:
        for writer in self.writers:
            writer.close()


def _fmt(value) -> str:
    return f"{value:.6g}" if isinstance(value, float) else str(value)


def read_metrics(path: Path) -> list[dict[str, float]]:
    """Every well-formed row of a metrics file as numbers; a malformed row (a half-written
    last line, a missing or non-numeric value) is dropped with a warning."""
    rows, _ = _parse(Path(path))
    return [{k: float(v) for k, v in row.items()} for row in rows]


def rows_to_keep(path: Path, expected: list[str], update: int, seeds: int) -> list[dict[str, str]]:
    """The rows of ``path`` a run resumed at ``update`` keeps: those logged up to it. Refuses a
    missing file or one of other columns (another run's); drops malformed rows with a warning."""
    if not path.exists():
        raise NormrlError(f"{path}: missing; --resume needs the metrics logged up to the "
                          f"checkpoint's update {update} (restore the file, or train afresh "
                          "into another --out)")
    rows, header = _parse(path)
    if header != expected:
        norms = (len(expected) - len(BASE_COLUMNS)) // 2
        raise NormrlError(f"{path}: its columns are not this run's ({len(header)} where the "
                          f"checkpoint's {norms} norms need {len(expected)}); is it another "
                          "run's?")
    kept, seen = [], set()
    for row in rows:
        seed, at = int(float(row["seed"])), int(float(row["update"]))
        if at > update:
            continue  # logged after the checkpoint: the resumed run logs it again
        if not 0 <= seed < seeds or (seed, at) in seen:
            _warn(path, f"a row of trial {seed} at update {at} is out of place; dropped")
            continue
        seen.add((seed, at))
        kept.append(row)
    return kept


def _parse(path: Path) -> tuple[list[dict[str, str]], list[str]]:
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise NormrlError(f"{path}: cannot read it: {exc.strerror or exc}") from None
    lines = text.splitlines(keepends=True)
    if lines and not lines[-1].endswith(("\n", "\r")):
        _warn(path, f"line {len(lines)} is half-written (the run was killed while writing it); "
                    "dropped")
        lines = lines[:-1]
    reader = csv.reader(lines)
    header = next(reader, [])
    rows = []
    for number, values in enumerate(reader, start=2):
        problem = _problem(values, header)
        if problem:
            _warn(path, f"line {number} {problem}; dropped")
            continue
        rows.append(dict(zip(header, values)))
    return rows, header


def _problem(values: list[str], header: list[str]) -> str | None:
    if len(values) != len(header):
        return f"has {len(values)} values where the header has {len(header)}"
    for name, value in zip(header, values):
        try:
            number = float(value)
        except ValueError:
            return f"has '{value[:20]}' for {name}, not a number"
        if name in ("seed", "update", "env_steps") and not (number >= 0 and number.is_integer()):
            return f"has {value} for {name}, not a count"
    return None


def _warn(path: Path, message: str) -> None:
    warnings.warn(f"{path}: {message}", NormrlWarning, stacklevel=3)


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


def steps_to(curve: list[dict[str, float]], threshold: float) -> int | None:
    return next((int(r["env_steps"]) for r in curve if r["adherence_rate"] >= threshold), None)
