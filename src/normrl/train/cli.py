"""``normrl train``: the TrainConfig dataclass as command-line flags."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from normrl.errors import NormrlError
from normrl.plots import plot_runs
from normrl.train.config import PRESETS, TrainConfig, add_dataclass_arguments, config_from_args
from normrl.train.metrics import read_metrics
from normrl.train.run import CHECKPOINT_SECONDS, make_env, run_training


def add_train_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "train", help="train a PPO policy on a normrl environment",
        description="Train PPO (JAX) on a normrl environment, all seeds at once. Writes "
                    "OUT/config.json, OUT/metrics.csv, OUT/summary.json, OUT/checkpoint.npz, "
                    "TensorBoard files under OUT/tensorboard and, unless --no-artifacts, "
                    "OUT/curve.png and OUT/episode.gif. The preset sets the PPO "
                    "hyper-parameters (fast, the default: tuned for a small CPU; paper: the "
                    "paper's); each default below is the one that takes effect, and explicit "
                    "flags win. --steps is rounded down to whole updates of "
                    "num_envs x num_steps env steps (at least one).")
    add_dataclass_arguments(parser, TrainConfig, presets=PRESETS)
    parser.add_argument("--steps", dest="total_steps", type=int, default=None,
                        help="alias of --total-steps")
    parser.add_argument("--resume", action="store_true",
                        help="continue the run saved in --out (its own config is used)")
    parser.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                        help="progress bar (default: on a terminal)")
    parser.add_argument("--stall-timeout", type=float, default=1800.0,
                        help="abort with a stack dump if one chunk of updates takes longer "
                             "(seconds)")
    parser.add_argument("--checkpoint-seconds", type=float, default=None,
                        help="also checkpoint at the end of the first chunk of updates this "
                             "long after the last checkpoint, so a kill loses at most about "
                             "that much work (default: 60)")
    parser.add_argument("--artifacts", action=argparse.BooleanOptionalAction, default=True,
                        help="at the end, write curve.png and episode.gif (the best trial's "
                             "policy) into --out (needs normrl[plot])")
    parser.set_defaults(handler=run_train)


def add_evaluate_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "evaluate", help="evaluate a trained policy",
        description="Play N seeded episodes with a checkpoint's policy (greedy by default) and "
                    "report the adherence rate, the mean episode length and its ratio to the "
                    "planner's shortest adherent episode, and each norm's violation rate. "
                    "--env/--institution/--goods re-ground or move an abstract policy "
                    "(transfer); a mismatched observation or action layout is refused.")
    parser.add_argument("checkpoint", help="OUT/checkpoint.npz of a training run")
    parser.add_argument("--env", help="environment id (default: the training one)")
    parser.add_argument("--institution", help="institution (default: the training one)")
    parser.add_argument("--goods", nargs="*", help="Goods grounding (default: the training one)")
    parser.add_argument("--episodes", type=int, default=100, help="episodes (default: 100)")
    parser.add_argument("--seed", type=int, default=0, help="evaluation seed (default: 0)")
    parser.add_argument("--trial", type=int, default=None,
                        help="which trained seed (default: the best final adherence)")
    parser.add_argument("--stochastic", action="store_true", help="sample actions")
    parser.add_argument("--shield", action=argparse.BooleanOptionalAction, default=False,
                        help="act through the one-step shield: actions after which a norm "
                             "would be violated are never chosen (default: off, the policy as "
                             "deployed without one)")
    parser.add_argument("--plan", type=int, default=20,
                        help="episodes to run the exact planner on for the optimality ratio "
                             "(0: none; default: 20)")
    parser.add_argument("--json", action="store_true", help="print JSON")
    parser.set_defaults(handler=run_evaluate)


def run_evaluate(args) -> int:
    # lazy: the normrl command starts without JAX
    from normrl.train.evaluate import (check_layout, config_for, evaluate, load_policy,
                                       network_policy, planner_optimum)

    if args.episodes < 1:
        raise NormrlError("--episodes must be at least 1")
    params, config, header = load_policy(args.checkpoint, args.trial)
    config = config_for(config, env=args.env, institution=args.institution,
                        goods=tuple(args.goods) if args.goods else None)
    env, env_params = make_env(config)
    check_layout(env, header, args.checkpoint)
    actions = env.num_actions if args.shield else 0
    if args.shield:
        from normrl.train.evaluate import shielded_env  # lazy: keeps the normrl command free of JAX

        env = shielded_env(env)
    optimum = planner_optimum(env, env_params, args.plan) if args.plan > 0 else None
    act = network_policy(params, greedy=not args.stochastic, shielded_actions=actions)
    result = evaluate(env, env_params, act, args.episodes, args.seed, optimum=optimum,
                      max_steps=config.max_steps)
    if args.json:
        print(json.dumps({**result.to_json(), "shield": args.shield}))
        return 0
    print(f"{config.env} ({config.view} view, {config.institution}, "
          f"Goods {goods_grounding(env, config)}), {result.episodes} episodes"
          + (", through the shield" if args.shield else ""))
    print(f"  adherence rate        {result.adherence_rate:.3f}")
    print(f"  mean episode length   {result.mean_length:.1f}")
    if result.length_ratio is not None:
        print(f"  length / optimum      {result.length_ratio:.2f} "
              f"(optimum {result.mean_optimal_length:.1f} on average)")
    elif optimum is not None:
        print("  length / optimum      no adherent episode among the planned ones")
    for norm, rate in zip(result.norms, result.norm_violation_rate):
        print(f"  violated {rate:6.3f}  {norm}")
    return 0


def goods_grounding(env, config) -> str:
    """The Goods the evaluation episodes draw: the re-grounding given, else the domain's."""
    if config.goods:
        return " or ".join(config.goods)
    arts = getattr(env.unwrapped.default_grounding(), "arts", {})
    return " or ".join(arts.get("Goods", ("the domain's",)))


def run_train(args) -> int:
    seconds = CHECKPOINT_SECONDS if args.checkpoint_seconds is None else args.checkpoint_seconds
    for flag, value in (("--checkpoint-seconds", seconds), ("--stall-timeout", args.stall_timeout)):
        if not value > 0:
            raise NormrlError(f"{flag} must be more than 0, got {value}")
    if args.resume:  # the run's own config, from its checkpoint; only where it is comes from here
        config = TrainConfig(out=args.out or TrainConfig.out)
    else:
        config = config_from_args(args)
    result = run_training(config, resume=args.resume, progress=args.progress,
                          stall_timeout=args.stall_timeout, checkpoint_seconds=seconds)
    summary = result.summary
    out = Path(summary["config"]["out"])
    written = ["config.json", "metrics.csv", "summary.json", "checkpoint.npz", "tensorboard/"]
    if args.artifacts:
        written += write_artifacts(out)
    print(format_summary(summary))
    print(f"wrote {out}/: {', '.join(written)}")
    return 0


def write_artifacts(out: Path) -> list[str]:
    """The learning curve and a GIF of the best trial's greedy policy."""
    # lazy: the normrl command starts without JAX
    from normrl.train.evaluate import load_policy
    from normrl.train.render import record_policy_gif

    params, config, _ = load_policy(out / "checkpoint.npz")
    label = f"{config.view} view, {config.reward}"
    plot_runs({label: read_metrics(out / "metrics.csv")}, out / "curve.png",
              f"{config.env}: {config.institution}")
    env, env_params = make_env(config)
    record_policy_gif(env, env_params, params, out / "episode.gif", seed=config.seed,
                      max_steps=min(config.max_steps, 300))
    return ["curve.png", "episode.gif"]


def format_summary(summary: dict) -> str:
    def at(value):
        return "not reached" if value is None else f"at {value:,} steps"

    done, config = summary["env_steps_per_seed"], summary.get("config", {})
    asked = config.get("total_steps")
    rounded = (f" (--steps {asked:,} rounded {'down' if done < asked else 'up'} to whole "
               f"updates of {config['num_envs'] * config['num_steps']:,})"
               if asked and asked != done else "")
    lines = [f"trials: {len(summary['final_adherence'])}, {done:,} env steps each{rounded}, "
             f"{summary['wall_seconds']:.0f} s wall"]
    rate = summary.get("env_steps_per_second")
    if rate:
        lines.append(f"throughput: {rate:,.0f} env steps/s after compilation "
                     f"({summary['compile_seconds']:.0f} s to compile)")
    trials = len(summary["final_adherence"])
    to99 = summary.get("steps_to_99", [None] * trials)  # absent in runs before it existed
    for i, (final, to90, reached99, length) in enumerate(zip(
            summary["final_adherence"], summary["steps_to_90"], to99,
            summary["final_episode_length"])):
        lines.append(f"  trial {i}: final adherence {final:.3f}, 90% adherence {at(to90)}, "
                     f"99% (1,000 episodes pooled) {at(reached99)}, "
                     f"episode length {length:.1f}")
    return "\n".join(lines)
