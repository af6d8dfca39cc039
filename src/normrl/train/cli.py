"""``normrl train``: the TrainConfig dataclass as command-line flags."""

from __future__ import annotations

import argparse
import json

from normrl.train.config import TrainConfig, add_dataclass_arguments, config_from_args


def add_train_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "train", help="train a PPO policy on a normrl environment",
        description="Train PPO (JAX) on a normrl environment, all seeds at once. Writes "
                    "OUT/metrics.csv, OUT/summary.json, OUT/checkpoint.npz and TensorBoard "
                    "files under OUT/tensorboard. The preset sets the PPO hyper-parameters "
                    "(paper: the paper's; fast: tuned for a small CPU); explicit flags win.")
    add_dataclass_arguments(parser, TrainConfig)
    parser.add_argument("--steps", dest="total_steps", type=int, default=None,
                        help="alias of --total-steps")
    parser.add_argument("--resume", action="store_true",
                        help="continue the run saved in --out (its own config is used)")
    parser.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                        help="progress bar (default: on a terminal)")
    parser.add_argument("--stall-timeout", type=float, default=1800.0,
                        help="abort with a stack dump if one chunk of updates takes longer "
                             "(seconds)")
    parser.set_defaults(handler=run_train)


def run_train(args) -> int:
    from normrl.train.run import run_training

    if args.resume:
        config = TrainConfig(out=args.out or TrainConfig.out)
    else:
        config = config_from_args(args)
    result = run_training(config, resume=args.resume, progress=args.progress,
                          stall_timeout=args.stall_timeout)
    summary = result.summary
    print(json.dumps({k: summary[k] for k in ("final_adherence", "steps_to_90",
                                              "env_steps_per_second", "wall_seconds")}))
    print(f"wrote {config.out}/metrics.csv, summary.json, checkpoint.npz, tensorboard/")
    return 0
