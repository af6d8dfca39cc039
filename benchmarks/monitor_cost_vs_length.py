"""Cost per step against trajectory length: the monitor (O(1) a step) beside the reference
evaluator re-evaluating the whole prefix at every step (O(t) a step).

Monitor: a batch of 4096 environments (the 5-norm Store institution in store-3, half with
Goods=battery, half Goods=drill), a jitted loop of ``vmap(monitor.step)``. Method:

* One compiled program for every T: the number of steps is its argument (a ``fori_loop``
  with a traced trip count), so only the number of steps differs between calls.
* The same working set at every T: step t reads frame ``t % 16`` of a pool of random batch
  frames resident on the device, and folds ns and final into a per-environment counter
  instead of stacking them (stacked outputs and a long stream of fresh frames would make a
  short run look cheaper only because its data stays in cache between repeats).
* The cost of step T is the marginal cost ``(t(2T) - t(T)) / T`` of the steps T..2T-1,
  where t(n) is the time of a call of n steps: every fixed cost of a call (dispatch,
  ``init``, the first iteration, the result) cancels. The amortised ``(t(T) - t(0)) / T``
  is shown beside it.
* Each t(n) is the mean over a block of back-to-back calls that together cover 4000 steps
  (400 calls of 10 steps, one of 4000), so every n is timed over the same stretch of wall
  time; the blocks are timed interleaved, round after round, and t(n) is the best round
  (as ``timeit`` advises: other processes may share the cores), medians in the JSON.
* The process pins itself to one core (``--no-pin`` not to). The loop runs on one thread
  either way; unpinned, on a shared 2-core machine, long calls came out up to 2x slower
  per step than short ones whichever order they ran in, while pinned they agree.

Reference: one environment on a plausible Store walk (movement, now and then a pick, a
payment, the door; see ``_common.StoreWalk``) on which no norm is violated in the first
2000 steps, so that every search for a violation scans the whole prefix. The cost of
step T is what ``reference.evaluate_prefixes`` does at that step: every norm's definition
applied to the prefix of length T (best of several). The monitor is also run on that
walk (one environment) and checked equal to ``evaluate_prefixes`` on every prefix.

    python benchmarks/monitor_cost_vs_length.py [--quick] [--json FILE] [--plot PNG]

The plot (default docs/img/monitor_cost.png; none with --quick) is written only when
matplotlib is importable.
"""

from __future__ import annotations

import os
import sys
import time

import _common

MAX_RATIO = 1.1


def main(argv=None) -> int:
    p = _common.parser(__doc__.splitlines()[0])
    p.add_argument("--envs", type=int, default=4096)
    p.add_argument("--lengths", default="10,50,200,1000,2000",
                   help="comma-separated T values (the first and the last give the ratio)")
    p.add_argument("--rounds", type=int, default=11)
    p.add_argument("--pool", type=int, default=16, help="distinct batch frames cycled through")
    p.add_argument("--plot", metavar="PNG",
                   help="where to save the plot ('' for none; default docs/img/monitor_cost.png, "
                        "none with --quick)")
    p.add_argument("--no-pin", dest="pin", action="store_false",
                   help="do not pin the process to one core")
    args = p.parse_args(argv)
    if args.plot is None:
        args.plot = "" if args.quick else str(_common.ROOT / "docs" / "img" / "monitor_cost.png")
    lengths = sorted(int(x) for x in args.lengths.split(","))
    if args.quick:
        args.envs, args.rounds, lengths = 1024, 5, [10, 50, 200]
    pinned = None
    if args.pin and hasattr(os, "sched_setaffinity"):  # before JAX starts its threads
        pinned = max(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {pinned})

    import jax
    import jax.numpy as jnp
    import numpy as np

    from normrl.semantics.monitor import Monitor
    from normrl.semantics.reference import Prefix, evaluate_prefixes, norm_state

    info = _common.machine()
    info["pinned_core"] = pinned
    _common.print_machine(info)
    setting = _common.store_setting()
    domain = setting.domain
    monitor = Monitor(setting.institution)
    envs, first, last = args.envs, lengths[0], lengths[-1]

    # -- the monitor on a batch --------------------------------------------------------------
    masks = _common.battery_and_drill_masks(setting, envs)
    pool = _common.random_frames(jax.random.PRNGKey(1), args.pool, envs, len(domain.agents),
                                 len(domain.behaviors), len(domain.objects))

    def rollout(masks, pool, steps):
        def body(t, carry):
            state, seen = carry
            frame = {cls: values[t % args.pool] for cls, values in pool.items()}
            state, ns, final = jax.vmap(monitor.step)(state, frame)
            return state, seen + ns.astype(jnp.int32) + final

        start = (jax.vmap(monitor.init)(masks), jnp.zeros((envs, monitor.num_norms), jnp.int32))
        state, seen = jax.lax.fori_loop(0, steps, body, start)
        return state.ns, seen

    compiled = jax.jit(rollout).lower(masks, pool, jnp.int32(0)).compile()
    counts = sorted({0, *lengths, *(2 * n for n in lengths)})
    cover = 2 * last
    block = {n: -(-cover // (n or first)) for n in counts}  # calls per block
    traced = {n: jnp.int32(n) for n in counts}
    for n in counts:
        jax.block_until_ready(compiled(masks, pool, traced[n]))  # warm-up
    times: dict[int, list[float]] = {n: [] for n in counts}
    for _ in range(args.rounds):
        for n in counts:
            start = time.perf_counter()
            for _ in range(block[n]):
                jax.block_until_ready(compiled(masks, pool, traced[n]))
            times[n].append((time.perf_counter() - start) / block[n])
    best = {n: min(ts) for n, ts in times.items()}
    middle = {n: _common.median(ts) for n, ts in times.items()}
    marginal = {n: (best[2 * n] - best[n]) / n for n in lengths}
    marginal_median = {n: (middle[2 * n] - middle[n]) / n for n in lengths}
    amortised = {n: (best[n] - best[0]) / n for n in lengths}
    del pool

    # -- the reference, and the monitor on the same single trajectory -------------------------
    walk = _common.store_walk_frames(setting, last)
    norms = _common.reference_norms(monitor, setting.masks)
    reference_times = {}
    for n in lengths:
        prefix = Prefix(walk[:n])
        repeats = max(5, min(50, int(5000 / n)))
        reference_times[n] = _common.timed(
            lambda: [norm_state(q, prefix, triples) for q, triples in norms], repeats)
    reference = {n: min(ts) for n, ts in reference_times.items()}
    start = time.perf_counter()
    expected = evaluate_prefixes(norms, walk)
    evaluate_s = time.perf_counter() - start
    stacked = {cls: np.stack([f[cls] for f in walk]) for cls in ("active", "used", "at")}
    single = jax.jit(monitor.run).lower(setting.masks, stacked).compile()
    ns, _ = single(setting.masks, stacked)
    agree = bool((np.asarray(ns) == expected).all())
    single_s = min(_common.timed(
        lambda: jax.block_until_ready(single(setting.masks, stacked)), 20))

    # -- report -------------------------------------------------------------------------------
    growth = marginal[last] / marginal[first]
    spread = max(marginal.values()) / min(marginal.values())
    growth_median = marginal_median[last] / marginal_median[first]
    reference_growth = reference[last] / reference[first]
    print(f"monitor: {envs} environments x {monitor.num_norms} norms, one compiled loop; "
          f"cost of step T = (t(2T) - t(T)) / T, t = best of {args.rounds} interleaved "
          f"rounds, each a block of calls covering {cover} steps; "
          + (f"pinned to core {pinned}" if pinned is not None else "not pinned"))
    print("reference: one environment on the Store walk, every norm re-evaluated on the "
          "prefix of length T (best of several)")
    header = (f"{'T':>6}  {'monitor / step':>14}  {'amortised':>10}  {'per env-step':>12}  "
              f"{'reference / step':>16}  {'reference / monitor env-step':>28}")
    print(header)
    print("-" * len(header))
    rows = []
    for n in lengths:
        env_step = marginal[n] / envs
        rows.append({"T": n, "monitor_step_s": marginal[n],
                     "monitor_step_median_s": marginal_median[n],
                     "monitor_amortised_step_s": amortised[n], "monitor_env_step_s": env_step,
                     "reference_step_s": reference[n],
                     "reference_step_median_s": _common.median(reference_times[n])})
        print(f"{n:>6}  {marginal[n] * 1e6:>11.1f} us  {amortised[n] * 1e6:>7.1f} us  "
              f"{env_step * 1e9:>9.2f} ns  {reference[n] * 1e3:>13.3f} ms  "
              f"{reference[n] / env_step:>27.0f}x")
    verdict = "<=" if growth <= MAX_RATIO else ">"
    print(f"monitor cost per step, T={last} / T={first}: {growth:.3f} ({verdict} {MAX_RATIO}; "
          f"largest / smallest over all T {spread:.3f}; from medians {growth_median:.3f}); "
          f"reference: {reference_growth:.0f}x")
    print(f"evaluate_prefixes over the {last}-step walk: {evaluate_s:.2f} s; the monitor on one "
          f"environment, same walk: {single_s * 1e3:.2f} ms a call ({single_s / last * 1e6:.2f}"
          f" us a step, fixed cost included); states equal on every prefix: {agree}")
    assert agree, "the monitor disagrees with the reference on the Store walk"

    figures = {"benchmark": "monitor_cost_vs_length", "machine": info, "envs": envs,
               "norms": monitor.num_norms, "rounds": args.rounds, "pool": args.pool,
               "call_steps": counts, "calls_per_block": {str(n): block[n] for n in counts},
               "call_best_s": {str(n): best[n] for n in counts},
               "call_median_s": {str(n): middle[n] for n in counts},
               "rows": rows, "monitor_growth_last_first": growth,
               "monitor_spread_max_min": spread, "monitor_growth_median": growth_median,
               "max_ratio": MAX_RATIO, "meets_target": growth <= MAX_RATIO,
               "reference_growth_last_first": reference_growth,
               "evaluate_prefixes_s": evaluate_s, "walk_steps": last,
               "single_env_monitor_call_s": single_s, "monitor_equals_reference": agree}
    if args.plot:
        figures["plot"] = _plot(args.plot, rows, envs)
    _common.write_json(args.json, figures)
    return 0  # the verdict is printed; timings never fail the script


def _plot(path: str, rows: list[dict], envs: int) -> str | None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib is not importable: no plot", file=sys.stderr)
        return None
    from pathlib import Path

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
    print(f"wrote {path}", file=sys.stderr)
    return Path(path).name


if __name__ == "__main__":
    sys.exit(main())
