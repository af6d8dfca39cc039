"""Monitor benchmarks: batched norm-updates/s, cost per step against trajectory length (beside
the reference evaluator), and the ``before`` norm against reelay on the same trace."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from normrl.bench import common
from normrl.grounding import Grounding
from normrl.institution import parse_institution
from normrl.monitor import Monitor
from normrl.semantics.reference import VIOLATED, evaluate_prefixes
from normrl.setting import Setting
from normrl.train.devices import even_mesh, mesh_size, shard_axis

THROUGHPUT_TARGET = 20e6  # norm-updates per second, the monitor's speed target
MAX_COST_RATIO = 1.1
REELAY_TARGET = 20.0  # our events/s over reelay's


def throughput(envs: int = 4096, steps: int = 2000, repeats: int = 7,
               log: Callable[[str], None] = print) -> dict[str, Any]:
    """``envs`` environments x the 5-norm Store institution x ``steps`` random frames, half
    the batch grounded Goods=battery and half Goods=drill in one program, in two layouts:
    ``rollout`` (``scan`` of ``vmap(monitor.step)``, as an RL rollout runs it) and
    ``vmap(run)``. With several JAX devices the batch is sharded over them. Both layouts are
    checked equal, and two environments equal to the reference on their first 64 steps."""
    setting = common.store_setting()
    domain = setting.domain
    monitor = Monitor(setting.institution)
    norms = monitor.num_norms
    masks = common.battery_and_drill_masks(setting, envs)
    frames = common.random_frames(jax.random.PRNGKey(0), steps, envs, len(domain.agents),
                                  len(domain.behaviors), len(domain.objects))
    mesh = even_mesh(envs, "env")  # as many devices as share the environments evenly
    masks, frames = shard_axis(masks, mesh, 0), shard_axis(frames, mesh, 1)  # frames: [T, E]
    devices = mesh_size(mesh)
    frame_bytes = sum(v.nbytes for v in frames.values())
    log(f"{envs} environments x {norms} norms x {steps} steps ({envs * norms * steps / 1e6:.1f}M "
        f"norm-updates a run; Goods=battery for {envs // 2} environments, Goods=drill for "
        f"{envs - envs // 2}); frames {frame_bytes / 2**20:.0f} MiB on {devices} "
        f"{jax.default_backend()} device(s)")

    def rollout(masks, frames):
        state = jax.vmap(monitor.init)(masks)

        def body(state, frame):
            state, ns, final = jax.vmap(monitor.step)(state, frame)
            return state, (ns, final)

        _, (ns, final) = jax.lax.scan(body, state, frames)
        return ns, final  # [T, E, N]

    def vmap_run(masks, frames):
        return jax.vmap(monitor.run, in_axes=(0, 1))(masks, frames)  # [E, T, N]

    figures: dict[str, Any] = {"envs": envs, "steps": steps, "norms": norms, "repeats": repeats,
                               "host_devices": devices, "target_updates_per_s":
                               THROUGHPUT_TARGET, "layouts": {}}
    outputs = {}
    for name, fn in (("rollout", rollout), ("vmap(run)", vmap_run)):
        start = time.perf_counter()
        compiled = jax.jit(fn).lower(masks, frames).compile()
        compile_s = time.perf_counter() - start
        outputs[name] = jax.block_until_ready(compiled(masks, frames))  # warm-up
        times = common.timed(lambda c=compiled: jax.block_until_ready(c(masks, frames)), repeats)
        med = common.median(times)
        rate = envs * norms * steps / med
        figures["layouts"][name] = {"compile_s": compile_s, "times_s": times, "median_s": med,
                                    "updates_per_s": rate, "env_steps_per_s": envs * steps / med,
                                    "meets_target": rate >= THROUGHPUT_TARGET}
        log(f"{name:>10}: compile {compile_s:.2f} s; run median {med * 1e3:.0f} ms (min "
            f"{min(times) * 1e3:.0f}, max {max(times) * 1e3:.0f}, {repeats} runs) -> "
            f"{rate / 1e6:.0f}M norm-updates/s ({envs * steps / med / 1e6:.1f}M env-steps/s)")

    ns_r, fin_r = (np.asarray(a) for a in outputs["rollout"])
    ns_v, fin_v = (np.asarray(a).swapaxes(0, 1) for a in outputs["vmap(run)"])
    if not ((ns_r == ns_v).all() and (fin_r == fin_v).all()):
        raise AssertionError("the two monitor layouts disagree")
    check_steps = min(steps, 64)
    for env in (0, envs - 1):
        env_masks = [np.asarray(m)[env] for m in masks]
        env_frames = [{cls: np.asarray(v[t, env]) for cls, v in frames.items()}
                      for t in range(check_steps)]
        expected = evaluate_prefixes(common.reference_norms(monitor, env_masks), env_frames)
        if not (ns_r[:check_steps, env] == expected).all():
            raise AssertionError(f"the monitor disagrees with the reference in environment {env}")
    figures["reference_check"] = {"environments": [0, envs - 1], "steps": check_steps,
                                  "agree": True}
    figures["norm_updates_per_s"] = figures["layouts"]["rollout"]["updates_per_s"]
    return figures


# before((Buyer, GetGoods, Goods), (Buyer, Pay, PayPlace)) grounded GetGoods=pick, Pay=transfer
# for robby, as a past-time formula: never a payment without a pick strictly before it, and never
# a pick at or after a payment. Its value is false exactly where the norm's state is v.
REELAY_FORMULA = "historically(({pay} -> pre(once{pick})) and ({pick} -> not(once{pay})))"
_BEFORE_ONLY = """institution: BeforeOnly
roles: [Buyer]
acts: [GetGoods, Pay]
arts: [Goods, PayPlace]
norms:
  - before((Buyer, GetGoods, Goods), (Buyer, Pay, PayPlace))
"""


def versus_reelay(steps: int = 200_000, envs: int = 4096, batch_steps: int = 2000,
                  repeats: int = 5, log: Callable[[str], None] = print) -> dict[str, Any]:
    """The ``before`` norm alone, checked by normrl's monitor and by reelay on the same Store
    walk of ``steps`` steps. reelay (a C++ monitor with Python bindings) takes one event per
    ``update`` call, as a Python user feeds it; normrl runs the walk as one scan
    (``single trace``) and the walk's first ``batch_steps`` steps in ``envs`` environments at
    once (``batched``, as in RL training). Verdicts are checked equal at every step."""
    try:
        # lazy: keeps the bench extra optional
        from reelay import discrete_timed_monitor
    except ImportError:
        return {"skipped": 'reelay is not installed (pip install "normrl[bench]")'}

    store = common.store_setting()
    setting = Setting(parse_institution(_BEFORE_ONLY), store.domain,
                      Grounding(roles={"Buyer": ("robby",)},
                                acts={"GetGoods": ("pick",), "Pay": ("transfer",)},
                                arts={"Goods": ("battery",), "PayPlace": ("register",)}))
    walk = common.store_walk_frames(setting, steps)
    frames = {cls: np.stack([f[cls] for f in walk]) for cls in ("active", "used", "at")}
    domain = setting.domain
    robby, pick, transfer = (domain.agents.index("robby"), domain.behaviors.index("pick"),
                             domain.behaviors.index("transfer"))
    events = [{"pick": bool(p), "pay": bool(q)} for p, q in
              zip(frames["active"][:, robby, pick], frames["active"][:, robby, transfer])]

    def run_reelay(condense: bool) -> list:
        monitor = discrete_timed_monitor(pattern=REELAY_FORMULA, condense=condense)
        return [monitor.update(e) for e in events]

    reelay_s = {}
    for condense in (False, True):
        reelay_s[condense] = min(common.timed(lambda c=condense: run_reelay(c), repeats))
    verdicts = [out["value"] for out in run_reelay(False)]

    monitor = Monitor(setting.institution)
    masks = setting.masks
    single = jax.jit(monitor.run).lower(masks, frames).compile()
    ns, _ = single(masks, frames)
    ours = np.asarray(ns)[:, 0] != VIOLATED
    if not (ours == np.array(verdicts)).all():
        step = int(np.flatnonzero(ours != np.array(verdicts))[0])
        raise AssertionError(f"normrl and reelay disagree at step {step}")
    single_s = min(common.timed(lambda: jax.block_until_ready(single(masks, frames)), repeats))

    batch_steps = min(batch_steps, steps)
    batch = {cls: jnp.broadcast_to(jnp.asarray(v[:batch_steps, None]),
                                   (batch_steps, envs) + v.shape[1:])
             for cls, v in frames.items()}
    batch_masks = jax.tree.map(lambda m: jnp.broadcast_to(m, (envs,) + m.shape), masks)

    def rollout(masks, frames):
        def body(state, frame):
            state, ns, _ = jax.vmap(monitor.step)(state, frame)
            return state, ns
        return jax.lax.scan(body, jax.vmap(monitor.init)(masks), frames)[1]

    batched = jax.jit(rollout).lower(batch_masks, batch).compile()
    batched_ns = np.asarray(batched(batch_masks, batch))[:, :, 0]  # [T, E]
    if not (batched_ns == np.asarray(ns)[:batch_steps, 0, None]).all():
        raise AssertionError("the batched monitor disagrees with the single-trace monitor")
    batched_s = min(common.timed(lambda: jax.block_until_ready(batched(batch_masks, batch)),
                                 repeats))
    reelay_rate = steps / min(reelay_s.values())
    figures = {"formula": REELAY_FORMULA, "steps": steps, "violated_from_step":
               int(np.argmin(ours)) if not ours.all() else None,
               "reelay_events_per_s": reelay_rate,
               "reelay_events_per_s_by_condense": {str(k): steps / v for k, v in reelay_s.items()},
               "single_trace_events_per_s": steps / single_s,
               "batched_envs": envs, "batched_steps": batch_steps,
               "batched_events_per_s": envs * batch_steps / batched_s}
    figures["ratio_vs_reelay"] = figures["batched_events_per_s"] / reelay_rate
    figures["ratio_vs_reelay_single_trace"] = figures["single_trace_events_per_s"] / reelay_rate
    figures["meets_target"] = figures["ratio_vs_reelay"] >= REELAY_TARGET
    log(f"before, on a {steps}-step Store walk: reelay {reelay_rate / 1e6:.2f}M events/s; "
        f"normrl one trace {figures['single_trace_events_per_s'] / 1e6:.1f}M/s "
        f"({figures['ratio_vs_reelay_single_trace']:.1f}x), {envs} traces at once "
        f"{figures['batched_events_per_s'] / 1e6:.0f}M/s ({figures['ratio_vs_reelay']:.0f}x); "
        "verdicts equal at every step")
    return figures
