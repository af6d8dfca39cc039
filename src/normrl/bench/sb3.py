"""Stable-Baselines3 PPO against normrl's JAX PPO (the fast preset) on the same environment
with the same network and epochs, side by side in one run.

SB3 steps :class:`normrl.adapters.gymnasium.GymnasiumEnv` (one jitted JAX env step per call)
in a ``DummyVecEnv``, the way a user of another library would; normrl's trainer runs rollout
and update as one compiled, vmapped program. Both figures count env steps per second with
training included, after compilation."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from normrl.bench.train import fast_updates, preset_throughput
from normrl.train.config import TrainConfig, with_preset

RATIO_TARGET = 30.0
ENV = "Store3-v0"


def _sb3_model(num_envs: int, n_steps: int, seed: int):
    """SB3 PPO with the fast preset's network, epochs and PPO constants on ``num_envs``
    :class:`~normrl.adapters.gymnasium.GymnasiumEnv` copies of :data:`ENV` in a DummyVecEnv."""
    # lazy: keeps the sb3 extra optional
    import torch
    from stable_baselines3 import PPO as SB3PPO
    from stable_baselines3.common.vec_env import DummyVecEnv

    # lazy: keeps the gym extra optional
    from normrl.adapters.gymnasium import GymnasiumEnv

    config = with_preset(TrainConfig(env=ENV, preset="fast"), {"env"})
    torch.set_num_threads(1)  # a 2x64 network gains nothing from a thread pool
    kwargs = {"institution": config.institution, "view": config.view,
              "reward": config.reward, "max_steps": config.max_steps}
    vec = DummyVecEnv([lambda: GymnasiumEnv(ENV, **kwargs) for _ in range(num_envs)])
    batch_size = min(256, n_steps * num_envs)  # SB3 warns on a partial minibatch
    model = SB3PPO("MlpPolicy", vec, n_steps=n_steps, batch_size=batch_size,
                   n_epochs=config.epochs, learning_rate=config.lr, gamma=config.gamma,
                   gae_lambda=config.gae_lambda, ent_coef=config.entropy,
                   clip_range=config.clip,
                   policy_kwargs={"net_arch": list(config.hidden),
                                  "activation_fn": torch.nn.Tanh}, seed=seed, verbose=0)
    return model, config, batch_size


def sb3_ppo(steps: int, num_envs: int = 16, n_steps: int = 64) -> dict[str, Any]:
    model, config, batch_size = _sb3_model(num_envs, n_steps, seed=0)
    warmup = n_steps * num_envs  # one rollout + update: JAX's env step compiles off the clock
    model.learn(total_timesteps=warmup)
    start = time.perf_counter()
    model.learn(total_timesteps=steps, reset_num_timesteps=False)
    seconds = time.perf_counter() - start
    done = model.num_timesteps - warmup
    return {"env": ENV, "env_steps": done, "seconds": seconds, "env_steps_per_s": done / seconds,
            "num_envs": num_envs, "num_steps": n_steps, "batch_size": batch_size,
            "epochs": config.epochs, "hidden": list(config.hidden)}


def sb3_section(quick: bool = False, log: Callable[[str], None] = print) -> dict[str, Any]:
    try:
        # lazy: keeps the sb3 extra optional
        import stable_baselines3  # noqa: F401
        import torch  # noqa: F401
    except ImportError:
        return {"skipped": 'Stable-Baselines3 is not installed (pip install "normrl[sb3]", '
                           'with the CPU build of torch)'}

    ours = preset_throughput("fast", ENV, chunks=1 if quick else 2,
                             updates_per_chunk=fast_updates(quick))
    theirs = sb3_ppo(4096 if quick else 20_000)
    ratio = ours["env_steps_per_s"] / theirs["env_steps_per_s"]
    log(f"SB3 PPO: {theirs['env_steps_per_s']:,.0f} env steps/s; normrl fast preset "
        f"{ours['env_steps_per_s']:,.0f}: {ratio:.0f}x (same env {ENV}, network "
        f"{theirs['hidden']}, {theirs['epochs']} epochs)")
    return {"env_steps_per_s": theirs["env_steps_per_s"], "ratio_fast_vs_sb3": ratio,
            "fast_env_steps_per_s": ours["env_steps_per_s"], "target_ratio": RATIO_TARGET,
            "meets_target": ratio >= RATIO_TARGET, "runs": {"sb3": theirs, "normrl": ours}}


def sb3_steps_to_adherence(max_steps: int = 500_000, threshold: float = 0.9, seed: int = 0,
                           num_envs: int = 16, n_steps: int = 64, window: int = 8,
                           log: Callable[[str], None] = print) -> dict[str, Any]:
    """SB3 PPO on the same setting as :func:`sb3_ppo` until the adherence rate of the
    episodes that ended in the last ``window`` rollouts (``window x num_envs x n_steps`` env
    steps, 8192 by default: the span of one row of normrl's fast-preset metrics) reaches
    ``threshold`` over at least ``num_envs`` episodes, or ``max_steps`` run out."""
    # lazy: keeps the sb3 extra optional
    from stable_baselines3.common.callbacks import BaseCallback

    class Adherence(BaseCallback):
        def __init__(self):
            super().__init__()
            self.rollouts: list[tuple[int, int, int]] = []  # (steps, episodes, adherent)
            self.episodes = self.adherent = 0
            self.reached: int | None = None

        def _on_step(self) -> bool:
            for done, info in zip(self.locals["dones"], self.locals["infos"]):
                if done:
                    self.episodes += 1
                    self.adherent += bool(info.get("adheres", False))
            return self.reached is None  # False stops learn() at the first step after it

        def _on_rollout_end(self) -> None:
            self.rollouts.append((self.num_timesteps, self.episodes, self.adherent))
            self.episodes = self.adherent = 0
            recent = self.rollouts[-window:]
            episodes = sum(r[1] for r in recent)
            rate = sum(r[2] for r in recent) / max(episodes, 1)
            if self.reached is None and len(recent) == window and episodes >= num_envs \
                    and rate >= threshold:
                self.reached = self.num_timesteps
            if len(self.rollouts) % 50 == 0:
                log(f"SB3: {self.num_timesteps:,} steps, adherence {rate:.0%} "
                    f"over the last {episodes} episodes")

    callback = Adherence()
    model, _, _ = _sb3_model(num_envs, n_steps, seed)
    start = time.perf_counter()
    model.learn(total_timesteps=max_steps, callback=callback)
    seconds = time.perf_counter() - start
    recent = callback.rollouts[-window:]
    episodes = sum(r[1] for r in recent)
    return {"env": ENV, "steps_to_threshold": callback.reached, "threshold": threshold,
            "env_steps": model.num_timesteps, "seconds": seconds,
            "final_adherence": sum(r[2] for r in recent) / max(episodes, 1),
            "rollouts": callback.rollouts, "seed": seed, "max_steps": max_steps}

