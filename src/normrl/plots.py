"""Learning curves like the paper's: per setting, the mean over seeds with a 95% confidence
band and the best seed, of cumulative reward and adherence rate against environment steps.
Matplotlib is an optional extra (``normrl[plot]``), imported on first use."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from normrl.errors import NormrlError

PANELS = (("episode_return", "cumulative reward"), ("adherence_rate", "adherence rate"))


def _pyplot():
    try:
        # lazy: keeps the plot extra optional
        import matplotlib

        matplotlib.use("Agg")
        # lazy: keeps the plot extra optional
        import matplotlib.pyplot as plt
    except ImportError:
        raise NormrlError("plotting needs matplotlib: pip install 'normrl[plot]'") from None
    return plt


def curves(rows: Sequence[Mapping[str, float]], key: str) -> tuple[np.ndarray, np.ndarray]:
    """``(env_steps[T], values[seeds, T])`` from metrics rows."""
    seeds = sorted({int(r["seed"]) for r in rows})
    steps = np.array(sorted({int(r["env_steps"]) for r in rows if int(r["seed"]) == seeds[0]}))
    values = np.full((len(seeds), len(steps)), np.nan)
    index = {s: i for i, s in enumerate(steps)}
    for r in rows:
        if int(r["env_steps"]) in index:
            values[seeds.index(int(r["seed"])), index[int(r["env_steps"])]] = r[key]
    return steps, values


def plot_runs(runs: Mapping[str, Sequence[Mapping[str, float]]], path: str | Path,
              title: str = "", note: str = "") -> Path:
    """One figure: a column per panel (reward, adherence), a line per run (label -> rows);
    ``note`` is written across the figure (say, that it has too few points to show much)."""
    plt = _pyplot()
    figure, axes = plt.subplots(1, len(PANELS), figsize=(6 * len(PANELS), 4), squeeze=False)
    for ax, (key, label) in zip(axes[0], PANELS):
        for colour, (name, rows) in zip(plt.rcParams["axes.prop_cycle"].by_key()["color"],
                                        runs.items()):
            steps, values = curves(rows, key)
            mean = np.nanmean(values, axis=0)
            ax.plot(steps, mean, color=colour, label=f"{name} (mean of {len(values)})")
            if len(values) > 1:
                half = 1.96 * np.nanstd(values, axis=0, ddof=1) / np.sqrt(len(values))
                ax.fill_between(steps, mean - half, mean + half, color=colour, alpha=0.2)
                best = int(np.nanargmax(np.nanmean(values[:, -max(1, len(steps) // 5):], axis=1)))
                ax.plot(steps, values[best], color=colour, linestyle="--", linewidth=0.9,
                        label=f"{name} (best seed)")
        ax.set_xlabel("environment steps")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    if runs:
        axes[0][0].legend(fontsize=8)
    if note:
        figure.text(0.5, 0.5, note, ha="center", va="center", fontsize=11, color="firebrick",
                    wrap=True, bbox={"facecolor": "white", "alpha": 0.85, "edgecolor": "firebrick"})
    if title:
        figure.suptitle(title)
    figure.tight_layout()
    path = Path(path)
    tmp = path.with_name(path.stem + ".tmp" + path.suffix)
    figure.savefig(tmp, dpi=110)
    plt.close(figure)
    tmp.replace(path)
    return path
