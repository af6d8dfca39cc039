"""What search actions cost: Store-v0 (abstract view, 5 norms) against the same store with
``SearchActions``, side by side; prints the figures.

    python benchmarks/search_step.py [--envs 640] [--steps 200] [--quick] [--json FILE]

Two measurements, each :func:`normrl.bench.envs.side_by_side` (the two in alternating calls,
CPU time of the process, the ratio the median of the rounds'):

- random actions with auto-reset, ``restart_after_violation`` (the actions' mix a policy
  starts with; three of the search store's 11 actions are ``go to``): the environment's part
  of a training step;
- every step ``go to Goods`` on the search store (a policy that searches all the time)
  against ``forward`` on the plain one.

640 environments is what ``exp4-B-abstract-search`` trains (64 per trial, 10 trials).
"""

from __future__ import annotations

import jax.numpy as jnp
from _common import machine, parser, print_machine, write_json

from normrl.bench.envs import side_by_side
from normrl.envs.registry import make
from normrl.envs.store.search import SearchActions


class Constant:
    """The wrapped environment with every action replaced by one (random actions in, the
    same action out), so that :func:`side_by_side` times one action throughout."""

    def __init__(self, env, action: int):
        self.env, self.action = env, action
        self.num_actions = env.num_actions

    def reset(self, key, params):
        return self.env.reset(key, params)

    def step(self, key, state, action, params):
        return self.env.step(key, state, jnp.int32(self.action), params)


def main() -> None:
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--envs", type=int, default=640)
    p.add_argument("--steps", type=int, default=200)
    args = p.parse_args()
    if args.quick:
        args.envs, args.steps = 64, 20
    info = machine()
    print_machine(info)
    env, params = make("Store-v0", institution="store", view="abstract",
                       reward="restart_after_violation")
    search = SearchActions(env)
    goods = search.action_names.index("go to Goods")
    forward = env.action_names.index("forward")
    figures = {"machine": info, "num_envs": args.envs, "steps": args.steps}
    cases = {"random actions, auto-reset": ((env, params), (search, params)),
             "go to Goods against forward": ((Constant(env, forward), params),
                                             (Constant(search, goods), params))}
    for label, (base, other) in cases.items():
        run = side_by_side(base, other, args.envs, args.steps, rounds=3 if args.quick else 7)
        # side_by_side's ratio is other / base in steps/s; its inverse is the cost
        cost = [1 / r for r in (run["ratio"], *run["ratio_range"])]
        print(f"{label:28s} Store-v0 {run['base_steps_per_s']:10,.0f} steps/s, with search "
              f"{run['other_steps_per_s']:8,.0f} steps/s: {cost[0]:.0f}x the time "
              f"({cost[2]:.0f}-{cost[1]:.0f}x)")
        figures[label] = {"store_steps_per_s": run["base_steps_per_s"],
                          "search_steps_per_s": run["other_steps_per_s"],
                          "time_ratio": cost[0], "time_ratio_range": cost[2:0:-1]}
    write_json(args.json, figures)


if __name__ == "__main__":
    main()
