"""Training adherence read from ``metrics.csv``, corrected for two artefacts of the rows.

1. Until every environment has run ``max_steps`` steps, the only finished episodes are those
   that ended early, and with the adherence reward those are the adherent ones: the rate is
   biased towards 1 (a policy adhering in 10% of its episodes can log 1.0 in its first row).
   Rows before ``num_envs x max_steps`` steps are not used.
2. A row covers ``log_every`` updates and may count a single finished episode, so one row is
   too noisy to decide "reached 90%". Rates are pooled over the trailing rows that together
   finish at least ``num_envs`` episodes.

Experiment 5 (two agents) has its own format, ``curves.json`` (:func:`exp5_curves`), and its
own figure (:func:`plot_exp5`).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from normrl.plots import _pyplot
from normrl.train.metrics import pooled, read_metrics


def unbiased_from(config: dict[str, Any]) -> int:
    return int(config["num_envs"]) * int(config["max_steps"])


def read_rows(directory: Path) -> list[dict[str, float]]:
    """``directory/metrics.csv`` (no rows when the run has not logged any)."""
    path = directory / "metrics.csv"
    return read_metrics(path) if path.exists() else []


def pool_trials(rows: list[dict[str, float]], summary: dict[str, Any], unbiased: bool = True,
                enough: int | None = None) -> list[list[dict[str, float]]]:
    """Per trial, its rows pooled over at least ``enough`` episodes (default ``num_envs``),
    from :func:`unbiased_from` on unless ``unbiased`` is False, as for the figures, whose
    captions say so."""
    if not rows:
        return []
    config = summary["config"]
    start = unbiased_from(config) if unbiased else 0
    enough = int(config["num_envs"]) if enough is None else enough
    return [pooled(rows, seed, enough, start)
            for seed in range(int(config["seeds"]))]


def trial_curves(directory: Path, summary: dict[str, Any], unbiased: bool = True,
                 enough: int | None = None) -> list[list[dict[str, float]]]:
    """:func:`pool_trials` of ``directory``'s metrics."""
    return pool_trials(read_rows(directory), summary, unbiased, enough)


def final(curve: list[dict[str, float]]) -> float | None:
    return curve[-1]["adherence_rate"] if curve else None


# -- Experiment 5 (two agents, independent PPO) ------------------------------------------
# ``run_exp5`` logs per chunk (a tenth of training) rather than per row: ``curves.json`` holds
# env_steps[C], episode_return[C, S, A], adherence_rate[C, S] (joint) and episode_length[C, S].

EXP5_CURVES = "curves.json"


def exp5_curves(directory: Path) -> dict[str, Any] | None:
    """``OUT/exp5/curves.json`` as arrays, or None when exp5 has not run."""
    path = directory / EXP5_CURVES
    if not path.exists():
        return None
    raw = json.loads(path.read_text())
    return {"env_steps": np.asarray(raw["env_steps"], float), "agents": list(raw["agents"]),
            **{k: np.asarray(raw[k], float)
               for k in ("episode_return", "adherence_rate", "episode_length")}}


def exp5_trials(curves: dict[str, Any], config: dict[str, Any]) -> list[dict[str, Any]]:
    """Per seed: final joint adherence and episode length (the last chunk), and the first
    chunk at >= 90% counted only from :func:`unbiased_from` on (the same bias as above)."""
    start = unbiased_from(config)
    steps, adherence = curves["env_steps"], curves["adherence_rate"]
    trials = []
    for seed in range(adherence.shape[1]):
        reached = [int(s) for s, a in zip(steps, adherence[:, seed]) if s >= start and a >= 0.9]
        trials.append({"final_adherence": float(adherence[-1, seed]),
                       "final_length": float(curves["episode_length"][-1, seed]),
                       "steps_to_90": reached[0] if reached else None})
    return trials


def plot_exp5(curves: dict[str, Any], path: Path, title: str) -> Path:
    """The paper's Figure "Experiment 5": rows mean over seeds (95% band) and best seed;
    columns each agent's cumulative reward and the joint adherence rate, against steps."""
    plt = _pyplot()
    steps, returns = curves["env_steps"], curves["episode_return"]  # [C], [C, S, A]
    seeds = returns.shape[1]
    # one best seed for both panels: the highest joint return over the last fifth of training
    tail = max(1, len(steps) // 5)
    best = int(np.argmax(returns[-tail:].sum(axis=2).mean(axis=0)))
    panels = [(returns[:, :, a], name) for a, name in enumerate(curves["agents"])]
    figure, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    for row, (reward_ax, adherence_ax) in enumerate(axes):
        for values, name in panels + [(curves["adherence_rate"], "joint")]:
            ax = reward_ax if name != "joint" else adherence_ax
            if row == 0:
                mean = values.mean(axis=1)
                ax.plot(steps, mean, label=name)
                if seeds > 1:
                    half = 1.96 * values.std(axis=1, ddof=1) / np.sqrt(seeds)
                    ax.fill_between(steps, mean - half, mean + half, alpha=0.2)
            else:
                ax.plot(steps, values[:, best], label=name)
        which = f"mean of {seeds} seeds (95% band)" if row == 0 else f"best seed ({best})"
        reward_ax.set(ylabel=f"cumulative reward\n{which}")
        adherence_ax.set(ylabel=f"joint adherence rate\n{which}", ylim=(-0.02, 1.02))
        reward_ax.legend(fontsize=8)
    for ax in axes.flat:
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("environment steps (per seed)")
    figure.suptitle(title)
    figure.tight_layout()
    tmp = path.with_name(path.stem + ".tmp" + path.suffix)
    figure.savefig(tmp, dpi=110)
    plt.close(figure)
    tmp.replace(path)
    return path
