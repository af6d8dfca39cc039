"""The Consignment institution on Jumanji's Knapsack, trained with normrl's PPO.

    python examples/knapsack/knapsack.py [--steps 200000] [--seeds 2]
    normrl train --env knapsack:make_env --steps 200000  # with examples/knapsack on PYTHONPATH

Knapsack (Jumanji, 8 items here): each step the packer picks an item; it goes into the bag
if it fits (reward: its value), and the episode ends when nothing fits any more or the pick
was invalid (too heavy, or packed already). Items' weights and values are drawn per
episode. The Consignment institution (``consignment.yaml``) is over the items: the reserved
ones stay out of the bag, and the bag holds a priority item when it is closed; the grounding
(``knapsack.grounding.yaml``) says which items those are. Jumanji is untouched: normrl sees
it through the setting files next to this one and :func:`labels`, a JAX function of
Jumanji's own state and timestep. Needs ``pip install -e ".[jax-envs]"``.

Result (``python examples/knapsack/knapsack.py``: 200,000 steps, 2 seeds; 2026-12-18, 2-core
AMD EPYC, no GPU, shared): greedy adherence 0.997 and 1.000 over 1000 fresh episodes per
seed (docs/experiments.md).
"""

from __future__ import annotations

from pathlib import Path

import jax.numpy as jnp

import normrl
from normrl.functional.gymnax import from_jumanji
from normrl.train import TrainConfig

HERE = Path(__file__).resolve().parent
SETTING = tuple(str(HERE / name) for name in
                ("consignment.yaml", "knapsack.domain.yaml", "knapsack.grounding.yaml"))
SPEC = normrl.FrameSpec.of(normrl.load_setting(*SETTING).domain)
ITEMS = len(SPEC.objects)
BUDGET = 2.0  # the bag's capacity; weights are uniform on [0, 1], so about four items fit
CONFIG = TrainConfig(total_steps=200_000, num_envs=64, num_steps=32, minibatch_size=512,
                     epochs=4, lr=1e-3, hidden=(64, 64))


def labels(state, action, next_state, info):
    """The frame of one Knapsack step; a state is Jumanji's ``(State, TimeStep)`` pair."""
    before, (after, timestep) = state[0], next_state
    packed = after.packed_items & ~before.packed_items  # bool[items]: what this step packed
    return (SPEC.empty()
            .set("active", "packer", "pack", value=jnp.any(packed))
            .set("active", "packer", "close", value=timestep.last())
            .replace("used", jnp.stack([packed, jnp.zeros_like(packed)])[None])
            .replace("at", after.packed_items[None]))


def make_env(reward: str = "stop_after_violation"):
    """``(env, params)``: Knapsack with the Consignment institution (the CLI's factory)."""
    import jumanji
    from jumanji.environments.packing.knapsack.generator import RandomGenerator

    inner = from_jumanji(jumanji.make("Knapsack-v1", generator=RandomGenerator(ITEMS, BUDGET)))
    env = normrl.wrap(inner, *SETTING, labeling=labels, reward=reward)
    return env, env.make_params()


def main(argv=None) -> None:
    from normrl.train.evaluate import example_main

    example_main(__doc__.splitlines()[0], make_env, CONFIG, max_steps=2 * ITEMS, argv=argv)


if __name__ == "__main__":
    main()
