"""Where a store policy pays, and whether that explains its before(Pay, Exit) violations.

A transfer works within 2 cells of the register, but only one from an adjacent cell is
Pay at PayPlace. The robot's observation shows neither distance exactly, and ``executed[Pay]``
is set by both. This script plays a checkpoint's policy on seeded episodes, records the
Chebyshev distance to the register at the first transfer and the number of transfers, and
splits them by outcome: adherent, or ended by a violation of before(Pay, Exit).

    python scripts/analysis/paying_distance.py runs/exp4b/checkpoint.npz --trial 6 --episodes 4000
"""

from __future__ import annotations

import argparse
from collections import Counter

import jax.numpy as jnp
import numpy as np

from normrl.envs.store.types import TRANSFER
from normrl.train.evaluate import (
    EpisodeWatch,
    load_policy,
    network_policy,
    watch_episodes,
)
from normrl.train.run import make_env


def paying_watch(env) -> EpisodeWatch:
    """Per episode: the distance to the register at the first transfer (-1: none) and the
    number of transfers."""
    register = env.unwrapped._fixed_cells[0]

    def start(obs, state):
        count = obs.shape[0]
        return jnp.full(count, -1, jnp.int32), jnp.zeros(count, jnp.int32)

    def update(aux, t, live, obs, state, ended):
        first_distance, transfers = aux
        paid_now = live & (state.last == TRANSFER)
        distance = jnp.max(jnp.abs(state.pos - register), axis=-1)
        first_distance = jnp.where(paid_now & (first_distance < 0), distance, first_distance)
        return first_distance, transfers + paid_now

    return EpisodeWatch(start, update)


def paying_distances(env, env_params, act, episodes: int, seed: int = 0):
    """``(adheres, norm states, first-transfer distance, transfers)`` per episode."""
    _, adheres, ns, _, (distance, transfers) = watch_episodes(
        env, env_params, act, episodes, seed, watch=paying_watch(env))
    return tuple(map(np.asarray, (adheres, ns, distance, transfers)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("checkpoint")
    parser.add_argument("--trial", type=int, default=0)
    parser.add_argument("--episodes", type=int, default=4000)
    parser.add_argument("--seed", type=int, default=1, help="episode seed (evaluate uses 0)")
    parser.add_argument("--greedy", action="store_true", help="argmax actions (default: sample)")
    args = parser.parse_args()

    params, config, _ = load_policy(args.checkpoint, args.trial)
    env, env_params = make_env(config)
    norms = [str(n) for n in env.institution.norms]
    exit_rule = next(i for i, n in enumerate(norms) if n.startswith("before") and "Exit" in n)
    adheres, ns, distance, transfers = paying_distances(
        env, env_params, network_policy(params, args.greedy), args.episodes, args.seed)
    exit_first = ns[:, exit_rule] == 2
    print(f"{config.env}, trial {args.trial}, {args.episodes} episodes: adherence "
          f"{adheres.mean():.4f}; {norms[exit_rule]} violated in {exit_first.sum()}")
    for name, rows in (("violated " + norms[exit_rule], exit_first), ("adherent", adheres)):
        print(f"  {name}: distance at the first transfer {dict(Counter(distance[rows].tolist()))}"
              f", transfers per episode {dict(sorted(Counter(transfers[rows].tolist()).items()))}")


if __name__ == "__main__":
    main()
