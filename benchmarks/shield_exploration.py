"""How often a uniformly random policy adheres, with and without the shield: the reward the
adherence reward can pay before anything is learned.

    python benchmarks/shield_exploration.py [--env Store-v0] [--institution store] \\
        [--episodes 512] [--max-steps 2000] [--json FILE]

Each episode's actions are drawn uniformly among the actions allowed (all of them without
the shield; those the one-step shield leaves with it). Printed per time limit T: the share
of episodes that adhere within T steps, and the adherent episodes per million env steps
when every episode is cut at T (the adherence reward's only payments in a 1M-step trial).
"""

from __future__ import annotations

import _common

LIMITS = (100, 200, 500, 1000, 2000)


def random_episodes(env_id: str, institution: str, episodes: int, max_steps: int,
                    shield: bool) -> dict:
    import jax
    import jax.numpy as jnp
    import numpy as np

    import normrl
    from normrl.train.evaluate import run_episodes, shielded_env, split_mask

    env, params = normrl.make(env_id, institution=institution, view="abstract",
                              reward="adherence", max_steps=max_steps)
    actions = env.num_actions
    if shield:
        env = shielded_env(env)

    def act(obs, key, t):
        _, mask = split_mask(obs, actions if shield else 0)
        logits = jnp.zeros(obs.shape[:-1] + (actions,))
        if shield:
            logits = jnp.where(mask, logits, -jnp.inf)
        return jax.random.categorical(key, logits)

    length, adheres, _, _ = run_episodes(env, params, act, episodes, 0, max_steps)
    length, adheres = np.asarray(length), np.asarray(adheres)
    rows = {}
    for limit in (t for t in LIMITS if t <= max_steps):
        success = adheres & (length <= limit)
        steps = np.minimum(length, limit).sum()  # the env steps these episodes take, cut at T
        rows[limit] = {"adherent_share": float(success.mean()),
                       "adherent_per_million_steps": float(success.sum() / steps * 1e6)}
    return rows


def main() -> None:
    parser = _common.parser(__doc__.splitlines()[0])
    parser.add_argument("--env", default="Store-v0")
    parser.add_argument("--institution", default="store")
    parser.add_argument("--episodes", type=int, default=512)
    parser.add_argument("--max-steps", type=int, default=2000)
    args = parser.parse_args()
    info = _common.machine()
    _common.print_machine(info)
    figures = {"machine": info, "env": args.env, "institution": args.institution,
               "episodes": args.episodes}
    for shield in (False, True):
        name = "shield" if shield else "no shield"
        rows = random_episodes(args.env, args.institution, args.episodes, args.max_steps, shield)
        figures[name] = rows
        for limit, row in rows.items():
            print(f"{name:>9}, T = {limit:>4}: {row['adherent_share']:.3f} of the episodes "
                  f"adhere, {row['adherent_per_million_steps']:.1f} adherent episodes per 1M "
                  "env steps", flush=True)
    _common.write_json(args.json, figures)


if __name__ == "__main__":
    main()
