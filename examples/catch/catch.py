"""The Patience institution on gymnax's Catch, trained with normrl's PPO.

    python examples/catch/catch.py [--steps 150000] [--seeds 2]
    normrl train --env catch:make_env --steps 150000     # with examples/catch on PYTHONPATH

Catch (``gymnax.make("Catch-bsuite")``): a ball falls from the top row of a 10 x 5 grid, one
row per step, and the paddle on the bottom row moves left, stays or moves right; +1 for a
catch, -1 for a miss. The Patience institution (``patience.yaml``) says *when* the paddle may
act: it moves only once the ball has fallen into the lower half of the grid, and it is under
the ball when the ball lands. gymnax is untouched: normrl sees it through the setting files
next to this one and :func:`labels`, a JAX function of gymnax's own state. Needs
``pip install -e ".[jax-envs]"``.

Result (``python examples/catch/catch.py``: 150,000 steps, 2 seeds; 2026-12-18, 2-core AMD
EPYC, no GPU, shared): greedy adherence 1.000 and 1.000 over 1000 fresh episodes per seed
(docs/experiments.md).
"""

from __future__ import annotations

from pathlib import Path

import normrl
from normrl.functional.gymnax import from_gymnax
from normrl.train import TrainConfig

HERE = Path(__file__).resolve().parent
SETTING = tuple(str(HERE / name) for name in
                ("patience.yaml", "catch.domain.yaml", "catch.grounding.yaml"))
SPEC = normrl.FrameSpec.of(normrl.load_setting(*SETTING).domain)
ROWS = 10  # Catch-bsuite's grid height (its default); the lower half starts at ROWS // 2
LEFT, STAY, RIGHT = 0, 1, 2  # gymnax Catch's actions
CONFIG = TrainConfig(total_steps=150_000, num_envs=64, num_steps=32, minibatch_size=512,
                     epochs=4, lr=1e-3, hidden=(64, 64))


def labels(state, action, next_state, info):
    """The frame of one Catch step, from gymnax's ``EnvState`` before and after it."""
    return (SPEC.empty()
            .set("active", "paddle", "left", value=action == LEFT)
            .set("active", "paddle", "stay", value=action == STAY)
            .set("active", "paddle", "right", value=action == RIGHT)
            .set("active", "paddle", "land", value=next_state.ball_y == next_state.paddle_y)
            .set("at", "paddle", "lower_half", value=state.ball_y >= ROWS // 2)
            .set("at", "paddle", "ball", value=next_state.paddle_x == next_state.ball_x))


def make_env(reward: str = "stop_after_violation"):
    """``(env, params)``: Catch-bsuite with the Patience institution (the CLI's factory)."""
    import gymnax

    inner = from_gymnax(*gymnax.make("Catch-bsuite", rows=ROWS))
    env = normrl.wrap(inner, *SETTING, labeling=labels, reward=reward)
    return env, env.make_params()


def main(argv=None) -> None:
    from normrl.train.evaluate import example_main

    example_main(__doc__.splitlines()[0], make_env, CONFIG, max_steps=4 * ROWS, argv=argv)


if __name__ == "__main__":
    main()
