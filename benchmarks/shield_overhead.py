"""The shield's cost, side by side in one run: PPO's training throughput (fast preset,
Store3-v0, one trial) without and with ``--shield``, interleaved, and in a two-agent world the time of one
mask per agent against the others' actions (``n × A`` simulated steps) and of the joint mask
(``A ** n``), beside one step.

    python benchmarks/shield_overhead.py [--quick] [--json FILE]
"""

from __future__ import annotations

import _common


def ppo_section(quick: bool) -> dict:
    """``normrl bench``'s row (:func:`normrl.bench.train.shield_overhead`): both programs
    compiled first, then their chunks of updates interleaved, the median ratio of the pairs."""
    from normrl.bench.train import shield_overhead

    figures = shield_overhead(quick, updates=2 if quick else 4)
    plain, shielded = figures["plain_env_steps_per_s"], figures["shield_env_steps_per_s"]
    print(f"PPO fast preset, Store3-v0, {figures['pairs']} interleaved pairs of "
          f"{figures['updates_per_chunk']} updates: median {_common.median(plain):,.0f} env "
          f"steps/s plain, {_common.median(shielded):,.0f} with --shield; median ratio "
          f"x{figures['shield_over_plain']:.2f} (pairs: "
          f"{', '.join(f'{s / p:.2f}' for s, p in zip(shielded, plain))})")
    return figures


def multi_agent_section(quick: bool) -> dict:
    import sys

    import jax
    import jax.numpy as jnp

    sys.path.insert(0, str(_common.ROOT))
    from normrl.functional import Shield
    from tests.wrap.shield_worlds import two_walkers

    env = two_walkers()
    params, shield, batch = env.make_params(), Shield(env), 256
    keys = jax.random.split(jax.random.key(0), batch)
    _, states = env.jit_batch_reset(keys, params)
    actions = jnp.zeros((batch, env.num_agents), jnp.int32)
    programs = {
        "step": jax.jit(jax.vmap(lambda k, s, a: env.step(k, s, a, params)[5]["ns"])),
        "agent_masks": jax.jit(jax.vmap(lambda k, s, a: shield.agent_masks(k, s, a, params))),
        "joint_mask": jax.jit(jax.vmap(lambda k, s, a: shield.joint_mask(k, s, params))),
    }
    rounds = 5 if quick else 50
    seconds = {}
    for name, fn in programs.items():
        jax.block_until_ready(fn(keys, states, actions))
        seconds[name] = _common.median(_common.timed(
            lambda: jax.block_until_ready(fn(keys, states, actions)), rounds))
    n, a = env.num_agents, env.num_actions
    print(f"two walkers, {batch} states: one step {seconds['step'] * 1e6:.0f} us; agent masks "
          f"({n}x{a} steps) x{seconds['agent_masks'] / seconds['step']:.1f}; joint mask "
          f"({a}^{n} steps) x{seconds['joint_mask'] / seconds['step']:.1f}")
    return {"two_walkers_seconds": seconds, "batch": batch}


def main() -> None:
    args = _common.parser(__doc__.splitlines()[0]).parse_args()
    info = _common.machine()
    _common.print_machine(info)
    figures = {"machine": info, **multi_agent_section(args.quick), **ppo_section(args.quick)}
    _common.write_json(args.json, figures)


if __name__ == "__main__":
    main()
