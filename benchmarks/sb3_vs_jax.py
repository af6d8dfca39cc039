"""Stable-Baselines3 PPO against normrl's JAX PPO on Store3-v0, side by side in one run.

    python benchmarks/sb3_vs_jax.py [--quick] [--json FILE]

The measurement is :func:`normrl.bench.sb3.sb3_section` (``normrl bench --only sb3``): both
train the same environment (Store3-v0, store-basic institution, abstract view,
restart_after_violation) with the same network (actor and critic 2x64, tanh) and the same PPO
epochs. SB3 steps ``normrl.adapters.gymnasium.GymnasiumEnv`` (one jitted JAX env step per
call) in a DummyVecEnv, the way a user of another library would; normrl's trainer runs rollout
and update as one compiled, vmapped program (the ``fast`` preset). Reported: env steps per
second of each, training included, after compilation, and their ratio. Needs
``pip install normrl[gym,sb3]``.
"""

from __future__ import annotations

import _common


def main() -> None:
    args = _common.parser(__doc__.splitlines()[0]).parse_args()
    from normrl.bench.sb3 import sb3_section

    info = _common.machine()
    _common.print_machine(info)
    _common.write_json(args.json, {"machine": info, **sb3_section(args.quick)})


if __name__ == "__main__":
    main()
