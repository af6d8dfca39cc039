"""Cost per step against trajectory length: the monitor (O(1) a step) beside the reference
evaluator, which re-evaluates the whole prefix at every step (O(t) a step).

Monitor: a batch of environments (the 5-norm Store institution in store-3, half Goods=battery,
half Goods=drill), one compiled loop of ``vmap(monitor.step)`` whose trip count is an
argument, so only the number of steps differs between calls. Every step reads frame
``t % pool`` of a pool resident on the device and folds ns and final into a per-environment
counter: the working set is the same at every T (a long stream of fresh frames would make a
short run look cheaper only because its data stays in cache). The cost of step T is the
marginal ``(t(2T) - t(T)) / T``, where t(n) is the time of a call of n steps, so every fixed
cost of a call cancels; each t(n) is the mean over a block of back-to-back calls covering the
same number of steps, blocks timed interleaved round after round, best round kept (other
processes may share the cores), medians beside it.

Reference: one environment on a plausible Store walk (:class:`~normrl.bench.common.StoreWalk`)
on which no norm is violated, so every search for a violation scans the whole prefix; the cost
of step T is every norm's definition applied to the prefix of length T.

``monitor_equals_reference`` is computed: the monitor's norm states against the reference's on
every prefix of that walk, and the timed program's own states after each of its short calls
(up to :data:`CHECKED_STEPS` steps) against the reference on the same frames, for one
battery and one drill environment of the batch.

Run it pinned to one core (:func:`normrl.bench.pinned.run_pinned`): the loop runs on one
thread either way, and unpinned on a shared 2-core machine long calls came out up to 2x slower
per step than short ones whichever order they ran in.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from normrl.bench import common
from normrl.monitor import Monitor
from normrl.semantics.reference import Prefix, evaluate_prefixes, norm_state

MAX_RATIO = 1.1
CHECKED_STEPS = 100  # the reference re-reads the prefix: keep its side of the check short


def cost_vs_length(envs: int = 4096, lengths: Sequence[int] = (10, 50, 200, 1000, 2000),
                   rounds: int = 11, pool: int = 16,
                   log: Callable[[str], None] = print) -> dict[str, Any]:
    lengths = sorted(lengths)
    setting = common.store_setting()
    domain = setting.domain
    monitor = Monitor(setting.institution)
    first, last = lengths[0], lengths[-1]
    masks = common.battery_and_drill_masks(setting, envs)
    frames = common.random_frames(jax.random.PRNGKey(1), pool, envs, len(domain.agents),
                                  len(domain.behaviors), len(domain.objects))

    def rollout(masks, frames, steps):
        def body(t, carry):
            state, seen = carry
            frame = {cls: values[t % pool] for cls, values in frames.items()}
            state, ns, final = jax.vmap(monitor.step)(state, frame)
            return state, seen + ns.astype(jnp.int32) + final

        start = (jax.vmap(monitor.init)(masks), jnp.zeros((envs, monitor.num_norms), jnp.int32))
        state, seen = jax.lax.fori_loop(0, steps, body, start)
        return state.ns, seen

    compiled = jax.jit(rollout).lower(masks, frames, jnp.int32(0)).compile()
    counts = sorted({0, *lengths, *(2 * n for n in lengths)})
    cover = 2 * last
    block = {n: -(-cover // (n or first)) for n in counts}  # calls per block
    traced = {n: jnp.int32(n) for n in counts}
    for n in counts:
        jax.block_until_ready(compiled(masks, frames, traced[n]))  # warm-up
    times: dict[int, list[float]] = {n: [] for n in counts}
    for _ in range(rounds):
        for n in counts:
            start = time.perf_counter()
            for _ in range(block[n]):
                jax.block_until_ready(compiled(masks, frames, traced[n]))
            times[n].append((time.perf_counter() - start) / block[n])
    best = {n: min(ts) for n, ts in times.items()}
    middle = {n: common.median(ts) for n, ts in times.items()}
    marginal = {n: (best[2 * n] - best[n]) / n for n in lengths}
    marginal_median = {n: (middle[2 * n] - middle[n]) / n for n in lengths}
    amortised = {n: (best[n] - best[0]) / n for n in lengths}
    batch_agrees = _batch_agrees(monitor, compiled, masks, frames, traced, pool, envs)
    del frames

    walk = common.store_walk_frames(setting, last)
    norms = common.reference_norms(monitor, setting.masks)
    reference_times = {}
    for n in lengths:
        prefix = Prefix(walk[:n])
        repeats = max(5, min(50, int(5000 / n)))
        reference_times[n] = common.timed(
            lambda prefix=prefix: [norm_state(q, prefix, triples) for q, triples in norms],
            repeats)
    reference = {n: min(ts) for n, ts in reference_times.items()}
    start = time.perf_counter()
    expected = evaluate_prefixes(norms, walk)
    evaluate_s = time.perf_counter() - start
    stacked = {cls: np.stack([f[cls] for f in walk]) for cls in ("active", "used", "at")}
    single = jax.jit(monitor.run).lower(setting.masks, stacked).compile()
    ns, _ = single(setting.masks, stacked)
    walk_agrees = bool((np.asarray(ns) == expected).all())
    if not (walk_agrees and batch_agrees):
        log("the monitor DISAGREES with the reference on "
            + ("the Store walk" if not walk_agrees else "the benched frames"))
    single_s = min(common.timed(lambda: jax.block_until_ready(single(setting.masks, stacked)),
                                20))

    growth = marginal[last] / marginal[first]
    rows = [{"T": n, "monitor_step_s": marginal[n], "monitor_step_median_s": marginal_median[n],
             "monitor_amortised_step_s": amortised[n], "monitor_env_step_s": marginal[n] / envs,
             "reference_step_s": reference[n],
             "reference_step_median_s": common.median(reference_times[n])} for n in lengths]
    header = (f"{'T':>6}  {'monitor / step':>14}  {'amortised':>10}  {'per env-step':>12}  "
              f"{'reference / step':>16}  {'reference / monitor env-step':>28}")
    log(f"monitor: {envs} environments x {monitor.num_norms} norms, best of {rounds} rounds; "
        "reference: one environment on the Store walk")
    log(header)
    log("-" * len(header))
    for r in rows:
        log(f"{r['T']:>6}  {r['monitor_step_s'] * 1e6:>11.1f} us  "
            f"{r['monitor_amortised_step_s'] * 1e6:>7.1f} us  {r['monitor_env_step_s'] * 1e9:>9.2f}"
            f" ns  {r['reference_step_s'] * 1e3:>13.3f} ms  "
            f"{r['reference_step_s'] / r['monitor_env_step_s']:>27.0f}x")
    return {"envs": envs, "norms": monitor.num_norms, "rounds": rounds, "pool": pool,
            "call_steps": counts, "calls_per_block": {str(n): block[n] for n in counts},
            "call_best_s": {str(n): best[n] for n in counts},
            "call_median_s": {str(n): middle[n] for n in counts}, "rows": rows,
            "cost_ratio": growth, "monitor_growth_last_first": growth,
            "monitor_spread_max_min": max(marginal.values()) / min(marginal.values()),
            "monitor_growth_median": marginal_median[last] / marginal_median[first],
            "max_ratio": MAX_RATIO, "meets_target": growth <= MAX_RATIO,
            "reference_growth_last_first": reference[last] / reference[first],
            "evaluate_prefixes_s": evaluate_s, "walk_steps": last,
            "single_env_monitor_call_s": single_s,
            "monitor_equals_reference": walk_agrees and batch_agrees,
            "first_T": first, "last_T": last}


def _batch_agrees(monitor, compiled, masks, frames, traced, pool: int, envs: int) -> bool:
    """The timed program's final norm states after each call of at most CHECKED_STEPS steps
    equal the reference's on the same frames, for the first (battery) and last (drill)
    environment."""
    counts = [n for n in traced if 0 < n <= CHECKED_STEPS]
    finals = {n: np.asarray(compiled(masks, frames, traced[n])[0]) for n in counts}
    host = {cls: np.asarray(values) for cls, values in frames.items()}
    for e in (0, envs - 1):
        norms = common.reference_norms(monitor, type(masks)(*(np.asarray(m[e]) for m in masks)))
        stream = [{cls: values[t % pool, e] for cls, values in host.items()}
                  for t in range(max(counts, default=0))]
        for n in counts:
            expected = [norm_state(q, Prefix(stream[:n]), triples) for q, triples in norms]
            if not (finals[n][e] == expected).all():
                return False
    return True


def plot_cost(path: str | Path, rows: list[dict], envs: int) -> str | None:
    """The monitor's cost per env-step and the reference's per step against T (log-log);
    ``None`` when matplotlib is not installed."""
    try:
        # lazy: keeps the plot extra optional
        import matplotlib

        matplotlib.use("Agg")
        # lazy: keeps the plot extra optional
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib is not importable: no plot", file=sys.stderr)
        return None
    ts = [r["T"] for r in rows]
    fig, ax = plt.subplots(figsize=(6, 3.6), dpi=120)
    ax.plot(ts, [r["reference_step_s"] * 1e6 for r in rows], "o-",
            label="reference: re-evaluate the prefix (one env)")
    ax.plot(ts, [r["monitor_env_step_s"] * 1e6 for r in rows], "s-",
            label=f"monitor: one env-step (batch of {envs})")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("step T (prefix length)")
    ax.set_ylabel("cost of step T (µs)")
    ax.set_title("Store institution, 5 norms: cost per step against T")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return Path(path).name
