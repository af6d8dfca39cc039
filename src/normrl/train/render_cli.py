"""``normrl render``: a GIF of one episode played by random actions or by the planner.

    normrl render Store-v0 --policy planner --institution store --seed 3 -o episode.gif

Wire it into ``normrl.cli`` with ``add_render_parser(subparsers)``; the handler is set as the
subparser's ``handler`` default and returns the exit status.
"""

from __future__ import annotations

import argparse
import json

from normrl._names import VIEWS
from normrl.envs.registry import ENV_IDS, make
from normrl.errors import NormrlError
from normrl.train.run import make_env


def add_render_parser(subparsers) -> argparse.ArgumentParser:
    render = subparsers.add_parser(
        "render", help="write a GIF of an episode (random actions or the planner)",
        description="Play one episode of a registered environment and write it as an animated "
                    "GIF: the world on the left, each norm coloured by its state (n grey, "
                    "f green, v red) on the right.")
    render.add_argument("env", choices=ENV_IDS, help="the environment")
    render.add_argument("-o", "--out", default="episode.gif", help="the GIF to write")
    render.add_argument("--policy", choices=("random", "planner"), default="random",
                        help="who acts: uniform random actions or the exact shortest plan")
    render.add_argument("--institution", default=None,
                        help="store-basic (default), store, or an institution YAML file")
    render.add_argument("--view", choices=VIEWS, default="standard")
    render.add_argument("--items", type=int, choices=(3, 13), default=None,
                        help="store size (Store-v0 only)")
    render.add_argument("--goods", default=None, help="the object grounded to Goods")
    render.add_argument("--seed", type=int, default=0, help="episode seed (layout and start)")
    render.add_argument("--steps", type=int, default=300, help="at most this many steps")
    render.add_argument("--fps", type=float, default=8.0)
    render.add_argument("--checkpoint", default=None,
                        help="play this training checkpoint's greedy policy instead; the "
                             "environment is the checkpoint's unless env options say otherwise")
    render.set_defaults(handler=run_render)
    return render


def run_render(args: argparse.Namespace) -> int:
    # lazy: the normrl command starts without JAX (JAX loads only to play)
    from normrl.envs.recording import record_gif

    policy = args.policy
    try:
        if args.checkpoint:
            env, params, policy = _checkpoint_policy(args)
        else:
            env, params = make(args.env, institution=args.institution or "store-basic",
                               view=args.view,
                               items=args.items, goods=args.goods)
    except (ValueError, FileNotFoundError) as error:  # the CLI prints NormrlError in one line
        raise NormrlError(str(error)) from error
    summary = record_gif(env, params, args.out, seed=args.seed, policy=policy,
                         max_steps=args.steps, fps=args.fps)
    print(json.dumps(summary))
    return 0


def _checkpoint_policy(args: argparse.Namespace):
    """The checkpoint's environment (re-grounded or moved by --env/--institution/--goods) and
    its greedy policy; a mismatched observation or action layout is refused."""
    # lazy: the normrl command starts without JAX (JAX loads only to play)
    from normrl.train.evaluate import check_layout, config_for, load_policy
    from normrl.train.render import greedy_policy

    policy_params, config, header = load_policy(args.checkpoint)
    config = config_for(config, env=args.env, institution=args.institution,
                        goods=(args.goods,) if args.goods else None)
    env, params = make_env(config)
    check_layout(env, header, args.checkpoint)
    return env, params, greedy_policy(policy_params)
