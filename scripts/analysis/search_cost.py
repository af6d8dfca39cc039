"""How much of a store policy's episode is spent searching for the Goods.

The planner's optimum, which ``normrl evaluate`` divides episode lengths by, knows where the
Goods stands; the robot only sees what its rays hit. This script plays a checkpoint's policy
on the evaluation episodes and splits each adherent episode at the first step where a ray
hits the Goods: the search before it, and the rest, which it compares with the planner's
shortest adherent episode from the state at that step. If the policy were optimal from
first sight on, its episodes would be (search + planner from first sight) / optimum long.

    python scripts/analysis/search_cost.py runs/exp4b/checkpoint.npz --trial 1 --episodes 200
"""

from __future__ import annotations

import argparse

import jax
import jax.numpy as jnp
import numpy as np

from normrl.train.evaluate import (
    EpisodeWatch,
    load_policy,
    network_policy,
    planner_optimum,
    watch_episodes,
)
from normrl.train.run import make_env


def first_sight_episodes(env, env_params, act, episodes: int, art: str, max_steps: int = 2000):
    """Play the evaluation episodes of seed 0 (``normrl evaluate``'s); per episode: the initial
    state, length, adherence, the step at which a ray first hits an object grounded to ``art``
    (-1: never) and the state then."""
    tags = env.num_arts + 4  # per ray: arts | other item | obstacle | missed | distance
    column = env.institution.arts.index(art)

    # with stacked frames the newest is the last; a shelf map comes after the frame
    newest = (getattr(env, "stack", 1) - 1) * env.unwrapped.observation_size

    def sees(obs):
        rays = obs[:, newest:newest + env.NUM_RAYS * tags].reshape(obs.shape[0], env.NUM_RAYS,
                                                                    tags)
        return rays[:, :, column].max(axis=1) > 0

    def start(obs, state):
        return jnp.where(sees(obs), 0, -1), state

    def update(aux, t, live, obs, state, ended):
        sight_t, sight_state = aux
        first = live & (sight_t < 0) & sees(obs) & ~ended
        sight_state = jax.tree.map(lambda new, old: jnp.where(
            first.reshape(first.shape + (1,) * (new.ndim - 1)), new, old), state, sight_state)
        return jnp.where(first, t + 1, sight_t), sight_state

    length, adheres, _, initial, (sight_t, sight_state) = watch_episodes(
        env, env_params, act, episodes, max_steps=max_steps, watch=EpisodeWatch(start, update))
    return initial, length, adheres, sight_t, sight_state


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("checkpoint")
    parser.add_argument("--trial", type=int, default=0)
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--art", default="Goods", help="the art searched for")
    parser.add_argument("--stochastic", action="store_true", help="sample actions")
    args = parser.parse_args()

    params, config, _ = load_policy(args.checkpoint, args.trial)
    env, env_params = make_env(config)
    optimum = planner_optimum(env, env_params)
    start, length, adheres, sight_t, sight_state = first_sight_episodes(
        env, env_params, network_policy(params, not args.stochastic), args.episodes, args.art)
    length, adheres, sight_t = np.asarray(length), np.asarray(adheres), np.asarray(sight_t)
    kept = adheres & (sight_t >= 0)
    from_start = optimum(start)
    shortest, after_sight = from_start[kept], optimum(sight_state)[kept]
    search, rest = sight_t[kept], length[kept] - sight_t[kept]
    print(f"{config.env}, trial {args.trial}, {args.episodes} episodes "
          f"({'sampled' if args.stochastic else 'greedy'} actions)")
    print(f"  adherence {adheres.mean():.3f}; adherent episodes / optimum "
          f"{np.mean(length[adheres] / from_start[adheres]):.2f}")
    print(f"  {kept.sum()} adherent episodes that saw the {args.art}: "
          f"{np.mean(length[kept] / shortest):.2f} x the optimum ({shortest.mean():.1f} steps)")
    print(f"  search: {search.mean():.1f} steps before a ray first hits the {args.art} "
          f"({np.mean(search == 0):.0%} see it from the start)")
    print(f"  after first sight: {rest.mean():.1f} steps, {np.mean(rest / after_sight):.2f} x "
          f"the planner's {after_sight.mean():.1f} from there")
    print(f"  search + planner from first sight: {np.mean((search + after_sight) / shortest):.2f}"
          " x the optimum")


if __name__ == "__main__":
    main()
