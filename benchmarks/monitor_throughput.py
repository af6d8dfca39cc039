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

import _common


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

    from normrl.bench.monitor import throughput

    info = _common.machine()
    _common.print_machine(info)
    figures = {"benchmark": "monitor_throughput", "machine": info,
               **throughput(args.envs, args.steps, args.repeats)}
    check = figures["reference_check"]
    print(f"monitor = reference on the first {check['steps']} steps of environments 0 "
          f"(battery) and {args.envs - 1} (drill); both layouts give the same states")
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
