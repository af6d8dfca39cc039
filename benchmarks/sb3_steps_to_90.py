"""Steps to 90% adherence: Stable-Baselines3 PPO against normrl's fast preset, same setting
(Store3-v0, store-basic, abstract view, restart_after_violation), same network and epochs.

    python benchmarks/sb3_steps_to_90.py [--sb3-seeds 1] [--seeds 3] [--max-steps 500000]

normrl: ``run_training`` of the fast preset, ``--seeds`` trials vmapped in one program; its
steps to 90% is the first metrics row (10 updates, 81,920 env steps) with at least 128 ended
episodes at >= 90% adherence. SB3: :func:`normrl.bench.sb3.sb3_steps_to_adherence`, the
first time the episodes ended over the last 8 rollouts (8,192 env steps) reach 90% over at
least 16 episodes. Both report wall time, training included.
"""

from __future__ import annotations

import tempfile

import _common


def main() -> None:
    p = _common.parser(__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=3, help="normrl trials (vmapped)")
    p.add_argument("--sb3-seeds", type=int, default=1, help="SB3 runs, one after the other")
    p.add_argument("--max-steps", type=int, default=500_000, help="SB3 budget per run")
    args = p.parse_args()
    import time

    from normrl.bench.sb3 import ENV, sb3_steps_to_adherence
    from normrl.train.config import TrainConfig, with_preset
    from normrl.train.run import run_training

    info = _common.machine()
    _common.print_machine(info)
    with tempfile.TemporaryDirectory() as out:
        given = {"env": ENV, "seeds": args.seeds, "total_steps": 1_000_000, "out": out}
        config = with_preset(TrainConfig(**given), set(given))
        start = time.perf_counter()
        summary = run_training(config, progress=False).summary
        ours = {"steps_to_90": summary["steps_to_90"], "final_adherence":
                summary["final_adherence"], "seconds": time.perf_counter() - start,
                "env_steps_per_s": summary["env_steps_per_second"]}
    print(f"normrl fast: steps to 90% {ours['steps_to_90']}, final adherence "
          f"{[round(a, 3) for a in ours['final_adherence']]}, {ours['seconds']:.0f} s for "
          f"{args.seeds} x 1M steps")
    theirs = [sb3_steps_to_adherence(args.max_steps, seed=s) for s in range(args.sb3_seeds)]
    for run in theirs:
        print(f"SB3 seed {run['seed']}: steps to 90% {run['steps_to_threshold']}, "
              f"{run['env_steps']:,} steps in {run['seconds']:.0f} s, final adherence "
              f"{run['final_adherence']:.3f}")
    _common.write_json(args.json, {"machine": info, "normrl": ours, "sb3": theirs})


if __name__ == "__main__":
    main()
