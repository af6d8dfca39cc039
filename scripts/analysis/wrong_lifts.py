"""Where a policy picks or lifts an object that is not the Goods: on a diagonal heading or a
straight one.

The act that takes the Goods (pick in the store, lift in the yard) takes whatever is in the
cell in front. On a diagonal heading the rays' middle one passes between the two cells beside
the front cell and meets them first, so beside a full shelf run or belt the robot does not see
what it takes. This script plays a checkpoint's policy (in its own environment or, with
``--env``, zero-shot in another) on seeded episodes and counts the takes of the Goods and of
anything else, by the heading they were made on.

    python scripts/analysis/wrong_lifts.py runs/src/checkpoint.npz --trial 2 \\
        --env FactoryYard-v0 --institution store-basic --episodes 300
"""

from __future__ import annotations

import argparse

import jax
import jax.numpy as jnp
import numpy as np

from normrl.envs.navigation import episode_masks
from normrl.train.evaluate import (
    EpisodeWatch,
    config_for,
    load_policy,
    network_policy,
    watch_episodes,
)
from normrl.train.run import make_env


def takes_watch(env) -> EpisodeWatch:
    """Per episode: takes of the Goods and of other objects, each on a straight and on a
    diagonal heading (int32[E, 2, 2]: [goods or other, straight or diagonal])."""
    institution = env.institution
    act, art = institution.acts.index("GetGoods"), institution.arts.index("Goods")

    def start(obs, state):
        return jnp.zeros((obs.shape[0], 2, 2), jnp.int32)

    def update(counts, t, live, obs, state, ended):
        world = jax.vmap(env.unwrapped_state)(state)
        masks = episode_masks(state)
        took = masks.act[:, act][jnp.arange(world.last.shape[0]), jnp.maximum(world.last, 0)]
        took = live & (world.last >= 0) & took
        held = jnp.maximum(world.held, 0)
        goods = masks.target[:, art][jnp.arange(held.shape[0]), held].astype(bool)
        other = (~goods).astype(jnp.int32)
        diagonal = (world.heading % 2).astype(jnp.int32)
        cell = jax.nn.one_hot(other * 2 + diagonal, 4, dtype=jnp.int32).reshape(-1, 2, 2)
        return counts + took[:, None, None] * cell

    return EpisodeWatch(start, update)


def takes(env, env_params, act, episodes: int, seed: int = 0):
    """``(adheres, counts int[E, 2, 2])`` per episode (see :func:`takes_watch`)."""
    _, adheres, _, _, counts = watch_episodes(env, env_params, act, episodes, seed,
                                              watch=takes_watch(env))
    return np.asarray(adheres), np.asarray(counts)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("checkpoint")
    parser.add_argument("--trial", type=int, default=0)
    parser.add_argument("--env", help="play in this environment (default: the training one)")
    parser.add_argument("--institution", help="with --env: the institution there")
    parser.add_argument("--episodes", type=int, default=300)
    parser.add_argument("--seed", type=int, default=7, help="episode seed (evaluate uses 0)")
    parser.add_argument("--greedy", action="store_true", help="argmax actions (default: sample)")
    args = parser.parse_args()

    params, trained, _ = load_policy(args.checkpoint, args.trial)
    config = config_for(trained, env=args.env, institution=args.institution)
    env, env_params = make_env(config)
    adheres, counts = takes(env, env_params, network_policy(params, args.greedy),
                            args.episodes, args.seed)
    total = counts.sum(axis=0)
    print(f"{config.env}, trial {args.trial}, {args.episodes} episodes: adherence "
          f"{adheres.mean():.3f}")
    for row, name in enumerate(("the Goods", "another object")):
        print(f"  takes of {name}: {total[row, 0]} on a straight heading, {total[row, 1]} on "
              f"a diagonal one (in {(counts[:, row].sum(axis=1) > 0).sum()} episodes)")


if __name__ == "__main__":
    main()
