"""Monitor throughput: norm-updates per second for a batch of environments.

4096 environments x the 5-norm Store institution (institutions/store.yaml grounded into
store-3), a jitted ``lax.scan`` over 2000 steps of random frames. The frames are generated
on the device before timing, so the figure is the monitor's, not the RNG's. The batch is
vmapped with per-environment grounding masks: the first half has Goods=battery, the
second Goods=drill, in the same compiled program.

Two layouts of the same work are timed:

* ``rollout``: ``scan`` over steps of ``vmap(monitor.step)``, as an RL rollout runs it;
* ``vmap(run)``: ``vmap`` over environments of ``monitor.run`` (a scan per environment).

Both return ns and final for every step and environment. Compile time is reported apart;
the figure is the median of several timed runs (``block_until_ready``).

    python benchmarks/monitor_throughput.py [--quick] [--json FILE] [--host-devices N]
                                            [--also-host-devices N]

``--host-devices N`` splits the CPU into N XLA devices and shards the batch over them
(``--xla_force_host_platform_device_count``), which lets XLA use every core;
``--also-host-devices N`` runs the one-device benchmark and then that one in a subprocess,
side by side.
"""

from __future__ import annotations

import os
import sys
import time

import _common

TARGET = 20e6  # norm-updates per second (issue 2)


def main(argv=None) -> int:
    p = _common.parser(__doc__.splitlines()[0])
    p.add_argument("--envs", type=int, default=4096)
    p.add_argument("--steps", type=int, default=2000)
    p.add_argument("--repeats", type=int, default=7)
    p.add_argument("--host-devices", type=int, default=1, metavar="N",
                   help="shard the batch over N host-platform devices (default 1)")
    p.add_argument("--also-host-devices", type=int, default=0, metavar="N",
                   help="then run again in a subprocess with --host-devices N, side by side")
    args = p.parse_args(argv)
    if args.quick:
        args.envs, args.steps, args.repeats = 256, 200, 3
    if args.host_devices > 1:  # must be set before JAX starts
        flag = f"--xla_force_host_platform_device_count={args.host_devices}"
        os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " " + flag).strip()

    import jax
    import numpy as np

    from normrl.semantics.monitor import Monitor
    from normrl.semantics.reference import evaluate_prefixes

    info = _common.machine()
    _common.print_machine(info)
    setting = _common.store_setting()
    domain = setting.domain
    monitor = Monitor(setting.institution)
    envs, steps, norms = args.envs, args.steps, monitor.num_norms
    masks = _common.battery_and_drill_masks(setting, envs)
    frames = _common.random_frames(jax.random.PRNGKey(0), steps, envs, len(domain.agents),
                                   len(domain.behaviors), len(domain.objects))
    if args.host_devices > 1:
        from jax.sharding import Mesh, NamedSharding
        from jax.sharding import PartitionSpec as P

        if envs % len(jax.devices()):
            p.error(f"--envs must be a multiple of the {len(jax.devices())} devices")
        mesh = Mesh(np.array(jax.devices()), ("env",))
        masks = jax.device_put(masks, NamedSharding(mesh, P("env")))
        frames = jax.device_put(frames, NamedSharding(mesh, P(None, "env")))
    frame_bytes = sum(v.nbytes for v in frames.values())
    print(f"{envs} environments x {norms} norms x {steps} steps "
          f"({envs * norms * steps / 1e6:.1f}M norm-updates a run; Goods=battery for "
          f"{envs // 2} environments, Goods=drill for {envs - envs // 2}); frames "
          f"{frame_bytes / 2**20:.0f} MiB on {len(jax.devices())} {jax.default_backend()} "
          f"device(s)")

    def rollout(masks, frames):
        state = jax.vmap(monitor.init)(masks)

        def body(state, frame):
            state, ns, final = jax.vmap(monitor.step)(state, frame)
            return state, (ns, final)

        _, (ns, final) = jax.lax.scan(body, state, frames)
        return ns, final  # [T, E, N]

    def vmap_run(masks, frames):
        ns, final = jax.vmap(monitor.run, in_axes=(0, 1))(masks, frames)
        return ns, final  # [E, T, N]

    figures = {"benchmark": "monitor_throughput", "machine": info, "envs": envs,
               "steps": steps, "norms": norms, "repeats": args.repeats,
               "host_devices": len(jax.devices()), "target_updates_per_s": TARGET,
               "layouts": {}}
    outputs = {}
    for name, fn in (("rollout", rollout), ("vmap(run)", vmap_run)):
        start = time.perf_counter()
        compiled = jax.jit(fn).lower(masks, frames).compile()
        compile_s = time.perf_counter() - start
        outputs[name] = jax.block_until_ready(compiled(masks, frames))  # warm-up
        times = _common.timed(lambda: jax.block_until_ready(compiled(masks, frames)),
                              args.repeats)
        med = _common.median(times)
        rate = envs * norms * steps / med
        figures["layouts"][name] = {"compile_s": compile_s, "times_s": times, "median_s": med,
                                    "updates_per_s": rate,
                                    "env_steps_per_s": envs * steps / med,
                                    "meets_target": rate >= TARGET}
        print(f"{name:>10}: compile {compile_s:.2f} s; run median {med * 1e3:.0f} ms "
              f"(min {min(times) * 1e3:.0f}, max {max(times) * 1e3:.0f}, {args.repeats} runs) "
              f"-> {rate / 1e6:.0f}M norm-updates/s ({envs * steps / med / 1e6:.1f}M env-steps/s)"
              f" {'>=' if rate >= TARGET else '<'} target {TARGET / 1e6:.0f}M")

    # the layouts agree, and spot checks against the reference evaluator: one environment
    # of each grounding, on the first steps
    ns_r, fin_r = (np.asarray(a) for a in outputs["rollout"])
    ns_v, fin_v = (np.asarray(a).swapaxes(0, 1) for a in outputs["vmap(run)"])
    assert (ns_r == ns_v).all() and (fin_r == fin_v).all(), "the two layouts disagree"
    check_steps = min(steps, 64)
    for env in (0, envs - 1):
        env_masks = [np.asarray(m)[env] for m in masks]
        env_frames = [{cls: np.asarray(v[t, env]) for cls, v in frames.items()}
                      for t in range(check_steps)]
        expected = evaluate_prefixes(_common.reference_norms(monitor, env_masks), env_frames)
        assert (ns_r[:check_steps, env] == expected).all(), f"environment {env} disagrees"
    figures["reference_check"] = {"environments": [0, envs - 1], "steps": check_steps,
                                  "agree": True}
    print(f"monitor = reference on the first {check_steps} steps of environments 0 "
          f"(battery) and {envs - 1} (drill); both layouts give the same states")
    if args.also_host_devices > 1:
        figures["with_host_devices"] = _side_by_side(args, figures)
    _common.write_json(args.json, figures)
    return 0


def _side_by_side(args, figures: dict) -> dict:
    """The same benchmark with the batch sharded over N host devices, in a subprocess (the
    device count is fixed when JAX starts), and the speed-up of each layout."""
    import json
    import subprocess
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "sharded.json")
        command = [sys.executable, __file__, "--host-devices", str(args.also_host_devices),
                   "--envs", str(args.envs), "--steps", str(args.steps),
                   "--repeats", str(args.repeats), "--json", out]
        print(f"--- again with --host-devices {args.also_host_devices}:")
        subprocess.run(command, check=True, stderr=subprocess.DEVNULL)
        with open(out) as f:
            sharded = json.load(f)
    for name, layout in sharded["layouts"].items():
        speedup = layout["updates_per_s"] / figures["layouts"][name]["updates_per_s"]
        layout["speedup_over_one_device"] = speedup
        print(f"{name:>10}: {speedup:.2f}x the one-device figure")
    return sharded


if __name__ == "__main__":
    sys.exit(main())
