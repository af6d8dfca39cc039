"""Experiment 5: buyer and seller of ``Market-v0`` trained in parallel by independent PPO
(:mod:`normrl.train.ippo`) over seeds, with per-agent curves, a summary and the figure."""

from __future__ import annotations

import dataclasses
from importlib.util import find_spec
from pathlib import Path
from typing import Any

import jax
import numpy as np

from normrl._io import write_json_atomic
from normrl.envs.market.make import make_market
from normrl.envs.market.planner import buyer_alone_plan
from normrl.experiments.curves import exp5_curves, plot_exp5
from normrl.experiments.report import EXP5_TITLE
from normrl.train.config import TrainConfig, with_preset
from normrl.experiments.market import MARKET_SETTINGS
from normrl.train.ippo import IPPO, train_seeds
from normrl.train.ippo_evaluate import evaluate_agents


def setting_config(name: str, preset: str) -> tuple[TrainConfig, bool]:
    """The config (shaping B, abstract view, ``preset`` then the setting's fields) and the
    sharing of Experiment 5's setting ``name``."""
    setting = MARKET_SETTINGS[name]
    # shaping B (restart_after_violation), the family that learned Experiment 4 best: with
    # transitions the 13-item market stayed at 0.19 joint adherence after 10 x 2M steps
    config = with_preset(TrainConfig(env="Market-v0", institution="market", view="abstract",
                                     reward="restart_after_violation", preset=preset))
    return dataclasses.replace(config, **setting.config), setting.shared


def run_exp5(out: str | Path, seeds: int = 10, steps: int = 2_000_000, *, items: int = 13,
             reward: str = "restart_after_violation", max_steps: int = 2000, plan: int = 8,
             config: TrainConfig | None = None, shared: bool = False,
             episodes: int = 100) -> dict[str, Any]:
    """Experiment 5: buyer and seller trained in parallel (abstract view, shaping); with
    ``shared`` one network for both robots, told apart by a one-hot of the robot
    (:class:`~normrl.train.ippo.IPPO`). The config's ``observe_at`` reaches the market.

    Writes ``out/curves.json`` (per chunk: env steps; per seed and agent: episode return;
    per seed: joint adherence rate and episode length), ``out/summary.json`` and, with
    matplotlib, ``out/exp5.png`` (the report's figure,
    :func:`~normrl.experiments.curves.plot_exp5`). The summary sets the final episode length
    against a lower bound: the mean over ``plan`` random starts of the buyer's optimum alone
    (:mod:`normrl.envs.market.planner`), and counts per trial the violations committed in
    training (one per norm, in the order of ``norms``) and the shield's fallbacks. A config
    with ``shield`` evaluates every trial's final policies on ``episodes`` sampled episodes,
    through the shield and without it (:func:`~normrl.train.ippo_evaluate.evaluate_agents`).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    # ``reward`` only picks the family of the default config; a given config keeps its own
    base = config or with_preset(TrainConfig(  # type: ignore[arg-type]
        env="Market-v0", institution="market", view="abstract", reward=reward))
    config = dataclasses.replace(base, total_steps=steps, seeds=seeds, max_steps=max_steps,
                                 env="Market-v0").resolved().validate()
    env, params = make_market(institution=config.institution, items=items, view=config.view,
                              reward=config.reward, max_steps=max_steps,
                              observe_at=config.observe_at)
    runners, metrics = train_seeds(config, env, params, seeds, shared=shared)
    chunks = metrics["episode_return"].shape[0]
    per_chunk = max(1, config.num_updates // 10)
    env_steps = [(i + 1) * per_chunk * config.batch_size for i in range(chunks)]
    curves = {"env_steps": env_steps, "agents": list(env.agents),
              "episode_return": metrics["episode_return"].tolist(),  # [C, S, A]
              "adherence_rate": metrics["adherence_rate"].tolist(),  # [C, S]
              "episode_length": metrics["episode_length"].tolist()}
    write_json_atomic(out / "curves.json", curves)
    final = {"final_adherence_rate": float(metrics["adherence_rate"][-1].mean()),
             "final_adherence_per_trial": metrics["adherence_rate"][-1].tolist(),
             "shared": shared,
             "final_episode_length": float(metrics["episode_length"][-1].mean()),
             "final_return": dict(zip(env.agents, metrics["episode_return"][-1].mean(0).tolist())),
             "norms": [str(n) for n in env.institution.norms],
             "training_violations": metrics["training_violations"].sum(0).tolist(),  # [S, N]
             "shield_fallbacks": metrics["shield_fallbacks"].sum(0).tolist(),
             "config": config.to_json(), "items": items}
    if config.shield:
        final["evaluation"] = _evaluations(config, env, params, runners, shared, episodes,
                                           max_steps)
    if plan > 0:
        bound = _buyer_alone_bound(env, params, plan, max_steps)
        final["buyer_alone_optimum"] = bound
        final["length_over_bound"] = final["final_episode_length"] / bound
    write_json_atomic(out / "summary.json", final)
    if find_spec("matplotlib") is not None:  # the figure needs the optional plot extra
        plot_exp5(exp5_curves(out), out / "exp5.png", EXP5_TITLE)
    return final


def _evaluations(config, env, params, runners, shared: bool, episodes: int,
                 max_steps: int) -> dict[str, list[dict[str, Any]]]:
    """Per trial, the final policies evaluated without the shield and through it."""
    trainer = IPPO(config, env, params, shared=shared)
    trials = jax.tree.leaves(runners.params)[0].shape[0]
    return {("shielded" if shield else "unshielded"): [
        evaluate_agents(trainer, jax.tree.map(lambda x, s=s: x[s], runners.params), episodes,
                        seed=1000 + s, shield=shield, max_steps=max_steps)
        for s in range(trials)] for shield in (False, True)}


def _buyer_alone_bound(env, params, starts: int, max_steps: int) -> float:
    lengths = []
    for i in range(starts):  # a handful of planner calls, outside any compiled loop
        _, state = env.jit_reset(jax.random.key(10_000 + i), params)
        lengths.append(len(buyer_alone_plan(env, state, max_steps)))
    return float(np.mean(lengths))
