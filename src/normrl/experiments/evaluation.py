"""Evaluate every trial of a checkpoint at once, in its own or another environment.

All trials play in one compiled program (episodes ``[trial * E, (trial + 1) * E)`` belong to
``trial``): compiling the evaluation costs more than running it on this CPU, and a setting
has up to ten trials.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import jax
import numpy as np

from normrl.semantics.reference import VIOLATED
from normrl.train.checkpoint import read_header
from normrl.train.config import TrainConfig
from normrl.train.evaluate import (MemoryPolicy, check_layout, choose, config_for,
                                   load_trial_params, planner_optimum, run_episodes,
                                   shielded_env, split_mask)
from normrl.train.masking import masked_logits
from normrl.train.networks import initial_memory, policy_step
from normrl.train.run import make_env


@dataclass(frozen=True)
class TrialResult:
    adherence_rate: float
    mean_length: float
    length_ratio: float | None
    """Mean over adherent, planned episodes of length / the planner's shortest adherent length."""
    norm_violation_rate: list[float]


@dataclass(frozen=True)
class TrialsEvaluation:
    env: str
    institution: str
    goods: list[str]
    episodes: int
    greedy: bool
    planned: int
    mean_optimal_length: float | None
    norms: list[str]
    trials: list[TrialResult]
    checkpoint_sha256: str

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> TrialsEvaluation:
        trials = [TrialResult(**t) for t in data["trials"]]
        return cls(**{**data, "trials": trials})


def file_sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def evaluate_trials(checkpoint: Path, env: str | None = None, institution: str | None = None,
                    goods: tuple[str, ...] | None = None, episodes: int = 100, seed: int = 0,
                    greedy: bool = False, plan: int = 32,
                    shield: bool = False) -> TrialsEvaluation:
    """``episodes`` per trial; the planner runs on ``plan`` episodes in all (spread over the
    trials), since it is an exact host-side search. ``shield``: the policies act through the
    one-step shield (their masked actions have probability 0), as ``normrl train --shield``
    trained them; without it they act as they would deployed unshielded."""
    header = read_header(checkpoint)
    trained = TrainConfig.from_json(header["config"])
    trials = trained.seeds
    params, header = load_trial_params(checkpoint, trials)
    config = config_for(trained, env=env, institution=institution,
                        goods=tuple(goods) if goods else None)
    environment, env_params = make_env(config)
    check_layout(environment, header, checkpoint)
    actions = environment.num_actions
    if shield:
        environment = shielded_env(environment)

    def step(obs, key, t, memory):
        obs, mask = split_mask(obs, actions if shield else 0)
        # obs [trials * episodes, size] -> each trial's network on its own block of episodes
        logits, _, memory = jax.vmap(policy_step)(params, obs.reshape(trials, episodes, -1),
                                                  memory.reshape(trials, episodes, -1))
        logits = masked_logits(logits.reshape(trials * episodes, -1), mask)
        return choose(logits, key, greedy), memory.reshape(trials * episodes, -1)

    act = MemoryPolicy(lambda count: initial_memory(params, count), step)

    length, adheres, ns, initial = run_episodes(environment, env_params, act, trials * episodes,
                                                seed, max_steps=config.max_steps)
    length = np.asarray(length).reshape(trials, episodes)
    adheres = np.asarray(adheres).reshape(trials, episodes)
    violated = (np.asarray(ns) == VIOLATED).reshape(trials, episodes, -1)

    optimal = np.full((trials, episodes), np.nan)
    per_trial = min(episodes, math.ceil(plan / trials)) if plan > 0 else 0
    optimum = planner_optimum(environment, env_params) if per_trial else None
    if optimum is not None:
        index = np.array([t * episodes + i for t in range(trials) for i in range(per_trial)])
        subset = jax.tree.map(lambda x: x[index], initial)
        optimal[:, :per_trial] = np.asarray(optimum(subset), np.float64).reshape(trials,
                                                                                  per_trial)
    results = []
    for t in range(trials):
        both = adheres[t] & ~np.isnan(optimal[t])
        ratio = float(np.mean(length[t][both] / optimal[t][both])) if both.any() else None
        results.append(TrialResult(float(adheres[t].mean()), float(length[t].mean()), ratio,
                                   [float(x) for x in violated[t].mean(axis=0)]))
    planned = optimal[~np.isnan(optimal)]
    return TrialsEvaluation(
        env=config.env, institution=config.institution, goods=list(config.goods),
        episodes=episodes, greedy=greedy, planned=int(planned.size),
        mean_optimal_length=float(planned.mean()) if planned.size else None,
        norms=[str(n) for n in environment.institution.norms], trials=results,
        checkpoint_sha256=file_sha256(checkpoint))
