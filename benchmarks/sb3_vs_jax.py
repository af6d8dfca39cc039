"""Stable-Baselines3 PPO against normrl's JAX PPO on Store3-v0, side by side in one run.

    python benchmarks/sb3_vs_jax.py [--quick] [--sb3-steps 20000] [--json FILE]

Both train the same environment (Store3-v0, store-basic institution, abstract view,
restart_after_violation) with the same network (actor and critic 2x64, tanh) and the same
PPO epochs. SB3 steps ``normrl.adapters.gymnasium.GymnasiumEnv`` (one jitted JAX env step per
call) in a DummyVecEnv, the way a user of another library would; normrl's trainer runs
rollout and update as one compiled, vmapped program (the ``fast`` preset). Reported: env
steps per second of each, training included, after compilation, and their ratio. Needs
``pip install normrl[gym,sb3]``.
"""

from __future__ import annotations

import time

import jax
from _common import machine, parser, print_machine, write_json

from normrl.train.config import TrainConfig, with_preset
from normrl.train.ppo import PPO, init_vmapped, train_chunk_vmapped
from normrl.train.run import make_env

ENV = "Store3-v0"


def jax_ppo(updates: int) -> dict:
    config = with_preset(TrainConfig(env=ENV, preset="fast", seeds=1), {"env", "seeds"})
    env, env_params = make_env(config)
    trainer = PPO(config, env, env_params)
    runners = init_vmapped(trainer, jax.random.split(jax.random.PRNGKey(0), 1))
    start = time.perf_counter()
    runners, _ = train_chunk_vmapped(trainer, runners, updates)  # compiles (updates is static)
    jax.block_until_ready(runners)
    compile_s = time.perf_counter() - start
    start = time.perf_counter()
    runners, _ = train_chunk_vmapped(trainer, runners, updates)
    jax.block_until_ready(runners)
    seconds = time.perf_counter() - start
    steps = updates * config.batch_size
    return {"env_steps": steps, "seconds": seconds, "env_steps_per_s": steps / seconds,
            "compile_s": compile_s, "hidden": list(config.hidden), "num_envs": config.num_envs,
            "num_steps": config.num_steps, "epochs": config.epochs,
            "minibatch_size": config.minibatch_size}


def sb3_ppo(steps: int, num_envs: int, config: TrainConfig) -> dict:
    import torch
    from stable_baselines3 import PPO as SB3PPO
    from stable_baselines3.common.vec_env import DummyVecEnv

    from normrl.adapters.gymnasium import GymnasiumEnv

    torch.set_num_threads(1)  # the 2x64 network gains nothing from a thread pool
    kwargs = {"institution": config.institution, "view": config.view,
              "reward": config.reward, "max_steps": config.max_steps}
    vec = DummyVecEnv([lambda: GymnasiumEnv(ENV, **kwargs) for _ in range(num_envs)])
    n_steps = 64
    model = SB3PPO("MlpPolicy", vec, n_steps=n_steps, batch_size=256, n_epochs=config.epochs,
                   learning_rate=config.lr, gamma=config.gamma, gae_lambda=config.gae_lambda,
                   ent_coef=config.entropy, clip_range=config.clip,
                   policy_kwargs={"net_arch": list(config.hidden),
                                  "activation_fn": torch.nn.Tanh}, seed=0, verbose=0)
    warmup = n_steps * num_envs  # one rollout + update, so JAX's env step compiles off the clock
    model.learn(total_timesteps=warmup)
    start = time.perf_counter()
    model.learn(total_timesteps=steps, reset_num_timesteps=False)
    seconds = time.perf_counter() - start
    done = model.num_timesteps - warmup
    return {"env_steps": done, "seconds": seconds, "env_steps_per_s": done / seconds,
            "num_envs": num_envs, "num_steps": n_steps, "batch_size": 256,
            "epochs": config.epochs, "hidden": list(config.hidden)}


def main() -> None:
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--sb3-steps", type=int, default=None,
                   help="SB3 env steps timed (default 20000, --quick 4096)")
    p.add_argument("--sb3-envs", type=int, default=16)
    args = p.parse_args()
    sb3_steps = args.sb3_steps or (4096 if args.quick else 20_000)
    info = machine()
    print_machine(info)
    config = with_preset(TrainConfig(env=ENV, preset="fast"), {"env"})
    figures = {"machine": info, "env": ENV,
               "jax": jax_ppo(2 if args.quick else 8),
               "sb3": sb3_ppo(sb3_steps, args.sb3_envs, config)}
    figures["ratio"] = figures["jax"]["env_steps_per_s"] / figures["sb3"]["env_steps_per_s"]
    for name in ("jax", "sb3"):
        r = figures[name]
        print(f"{name:4s} PPO: {r['env_steps_per_s']:>10,.0f} env-steps/s ({r['env_steps']:,} steps "
              f"in {r['seconds']:.1f} s; {r['num_envs']} envs x {r['num_steps']} steps, hidden "
              f"{r['hidden']}, {r['epochs']} epochs)")
    print(f"normrl JAX PPO / SB3 PPO: {figures['ratio']:.1f}x env-steps/s")
    write_json(args.json, figures)


if __name__ == "__main__":
    main()
