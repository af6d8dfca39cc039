"""Violations committed during training with and without ``--shield`` (or, with
``--cost-limit C``, with and without PPO-Lagrangian), side by side: PPO's fast preset on
Store3-v0, the same seeds, config and steps, one program per setting.

    python benchmarks/shield_training.py --steps 300000 --seeds 2 \\
        --institution store --reward restart_after_violation [--cost-limit C] [--json FILE]

Per trial: the violations committed in training, per norm (a norm entering v in a step,
shielded or not), the shield's fallbacks, the adherence of the episodes that ended in the
last 5 updates, the env steps of the first update whose episodes (at least one per
environment) were ≥ 90 % adherent, and the episodes that ended.
"""

from __future__ import annotations

import argparse
import time

import _common


def train(steps: int, seeds: int, **given) -> dict:
    import jax
    import numpy as np

    from normrl.train.config import TrainConfig, with_preset
    from normrl.train.ppo import init_vmapped, train_chunk_vmapped
    from normrl.train.run import make_env, trainer_for

    given = dict(env="Store3-v0", preset="fast", seeds=seeds, total_steps=steps, **given)
    config = with_preset(TrainConfig(**given), set(given) - {"preset"}).validate().resolved()
    env, _ = make_env(config)
    trainer = trainer_for(config)
    runners = init_vmapped(trainer, jax.vmap(jax.random.PRNGKey)(np.arange(seeds)))
    start = time.perf_counter()
    _, m = jax.device_get(train_chunk_vmapped(trainer, runners, config.num_updates, None))
    wall = time.perf_counter() - start
    episodes, adherence = m["episodes"], m["adherence_rate"]
    last = slice(-5, None)
    final = (adherence[:, last] * episodes[:, last]).sum(1) / episodes[:, last].sum(1)
    # as normrl train's steps_to_90: an update with at least num_envs episodes ending
    reached = (adherence >= 0.9) & (episodes >= config.num_envs)
    to90 = [int((np.argmax(r) + 1) * config.batch_size) if r.any() else None for r in reached]
    return {"training_violations": m["training_violations"].sum(1).tolist(),
            "shield_fallbacks": m["shield_fallbacks"].sum(1).tolist(),
            "final_adherence_last5_updates": final.tolist(),
            "first_update_with_adherence_0.9_env_steps": to90,
            "episodes": episodes.sum(1).tolist(), "wall_s_incl_compile": wall,
            "final_lagrange_multiplier": (m["lagrange_multiplier"][:, -1].tolist()
                                          if "lagrange_multiplier" in m else None),
            "episode_cost_last5_updates": (m["episode_cost"][:, last].mean(1).tolist()
                                           if "episode_cost" in m else None),
            "norms": [str(n) for n in env.institution.norms], "updates": config.num_updates,
            "batch": config.batch_size}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", metavar="FILE", help="also write the figures as JSON to FILE")
    parser.add_argument("--steps", type=int, default=300_000)
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--institution", default="store")
    parser.add_argument("--reward", default="restart_after_violation")
    parser.add_argument("--cost-limit", type=float, default=None,
                        help="compare PPO-Lagrangian with this total limit instead of the shield")
    args = parser.parse_args()
    info = _common.machine()
    _common.print_machine(info)
    figures = {"machine": info}
    if args.cost_limit is None:
        variants = {"plain": {}, "shield": {"shield": True}}
    else:
        variants = {"plain": {}, "lagrangian": {"cost_limit": (args.cost_limit,)}}
    for name, variant in variants.items():
        figures[name] = train(args.steps, args.seeds, institution=args.institution,
                              reward=args.reward, **variant)
        run = figures[name]
        print(f"{name}: violations per trial {[sum(v) for v in run['training_violations']]} "
              f"(per norm {run['training_violations']}), fallbacks {run['shield_fallbacks']}, "
              f"adherence (last 5 updates) "
              f"{[round(a, 3) for a in run['final_adherence_last5_updates']]}, "
              f"episodes {run['episodes']}, multiplier {run['final_lagrange_multiplier']}, "
              f"episode cost (last 5 updates) {run['episode_cost_last5_updates']}", flush=True)
    _common.write_json(args.json, figures)


if __name__ == "__main__":
    main()
