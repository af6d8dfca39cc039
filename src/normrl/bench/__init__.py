"""``normrl bench``: every performance figure of normrl, measured side by side in one run.

Sections (each a function of this package, also behind the scripts in ``benchmarks/``):

* ``monitor``: batched norm-updates/s (:func:`normrl.bench.monitor.throughput`), cost per
  step at the longest T over the shortest (:mod:`normrl.bench.cost`, pinned to one core in a
  child process) and the ``before`` norm against reelay (:func:`~normrl.bench.monitor.versus_reelay`);
* ``env``: env + monitor steps/s of the store, the factory yard and the market;
* ``train``: PPO's paper and fast presets, IPPO in the market, the matmul roofline;
* ``wrappers``: what NormWrapper and NormVectorWrapper add to a Gymnasium step, SB3 PPO on a
  wrapped env against the raw one, ``normrl verify`` on a short file (:mod:`normrl.bench.wrappers`);
* ``sb3``: Stable-Baselines3 PPO against the fast preset.

:func:`run_bench` returns the figures as one JSON-ready dict; a section that cannot run (a
missing optional package) holds ``{"skipped": why}`` instead of numbers.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import Any

from normrl.bench.pinned import run_pinned
from normrl.bench.wrappers import wrappers_section

SECTIONS = ("monitor", "env", "train", "wrappers", "sb3")


@dataclass(frozen=True)
class BenchSizes:
    """How big each measurement is; :data:`FULL` and :data:`QUICK` are the CLI's."""

    monitor_envs: int = 4096
    """Environments of the norm-updates/s batch."""
    monitor_steps: int = 2000
    """Steps of the norm-updates/s batch."""
    repeats: int = 7
    """Timed calls per figure (median or best, as each figure says)."""
    cost_envs: int = 4096
    """Environments of the cost-per-step loop."""
    cost_lengths: tuple[int, ...] = (10, 50, 200, 1000, 2000)
    """Trajectory lengths T of the cost-per-step figure (its ratio: the last over the first)."""
    cost_rounds: int = 11
    """Interleaved timing rounds of the cost-per-step loop."""
    reelay_steps: int = 200_000
    """Length of the Store walk fed to reelay and to one monitor."""
    env_envs: int = 4096
    """Environments per env-steps/s figure."""
    env_steps: int = 200
    """Steps per env-steps/s call."""
    quick: bool = False
    """Smaller training and SB3 budgets."""


FULL = BenchSizes()
QUICK = BenchSizes(monitor_envs=1024, monitor_steps=500, repeats=3, cost_envs=1024,
                   cost_lengths=(10, 50, 200), cost_rounds=5, reelay_steps=50_000,
                   env_envs=1024, env_steps=50, quick=True)


def _monitor(sizes: BenchSizes, log) -> dict[str, Any]:
    # lazy: the normrl command starts without JAX
    from normrl.bench.monitor import throughput, versus_reelay

    batch = throughput(sizes.monitor_envs, sizes.monitor_steps, sizes.repeats, log=log)
    cost = run_pinned("normrl.bench.cost:cost_vs_length",
                      {"envs": sizes.cost_envs, "lengths": list(sizes.cost_lengths),
                       "rounds": sizes.cost_rounds})
    reelay = versus_reelay(sizes.reelay_steps, envs=sizes.monitor_envs,
                           batch_steps=min(2000, sizes.monitor_steps), repeats=3, log=log)
    first, last = sizes.cost_lengths[0], sizes.cost_lengths[-1]
    log(f"cost per step T={last} / T={first}: {cost['cost_ratio']:.3f} (reference: "
        f"{cost['reference_growth_last_first']:.0f}x)")
    figures = {"norm_updates_per_s": batch["norm_updates_per_s"],
               f"cost_ratio_T{last}_vs_T{first}": cost["cost_ratio"],
               "cost_ratio": cost["cost_ratio"],
               "reelay_events_per_s": reelay.get("reelay_events_per_s"),
               "ratio_vs_reelay": reelay.get("ratio_vs_reelay"),
               "details": {"throughput": batch, "cost": cost, "reelay": reelay}}
    if "skipped" in reelay:
        figures["reelay_skipped"] = reelay["skipped"]
    return figures


def _env(sizes: BenchSizes, log) -> dict[str, Any]:
    # lazy: the normrl command starts without JAX
    from normrl.bench.envs import env_section

    return env_section(sizes.env_envs, sizes.env_steps, min(3, sizes.repeats), log=log)


def _train(sizes: BenchSizes, log) -> dict[str, Any]:
    # lazy: the normrl command starts without JAX
    from normrl.bench.train import train_section

    return train_section(sizes.quick, log=log)


def _wrappers(sizes: BenchSizes, log) -> dict[str, Any]:
    return wrappers_section(sizes.quick, log=log)


def _sb3(sizes: BenchSizes, log) -> dict[str, Any]:
    # lazy: the normrl command starts without JAX
    from normrl.bench.sb3 import sb3_section

    return sb3_section(sizes.quick, log=log)


_RUNNERS: dict[str, Callable[[BenchSizes, Callable[[str], None]], dict[str, Any]]] = {
    "monitor": _monitor, "env": _env, "train": _train, "wrappers": _wrappers, "sb3": _sb3}


def run_bench(sizes: BenchSizes = FULL, sections: Sequence[str] = SECTIONS,
              log: Callable[[str], None] = print) -> dict[str, Any]:
    """The figures of ``sections``, in order, with the machine and each section's wall time.
    A section that fails records its error and the others still run."""
    # lazy: the normrl command starts without JAX
    from normrl.bench.common import describe_machine, machine

    unknown = [s for s in sections if s not in _RUNNERS]
    if unknown:
        raise ValueError(f"unknown bench section(s) {unknown}; expected some of {SECTIONS}")
    info = machine()
    log(describe_machine(info))
    figures: dict[str, Any] = {"machine": info, "sizes": asdict(sizes)}
    for name in sections:
        log(f"-- {name}")
        start = time.perf_counter()
        try:
            section = _RUNNERS[name](sizes, log)
        except ImportError as error:
            section = {"skipped": f"{error}"}
        except Exception as error:  # noqa: BLE001 - one failing section must not hide the rest
            section = {"error": f"{type(error).__name__}: {error}"}
        section["wall_s"] = time.perf_counter() - start
        figures[name] = section
    return figures
