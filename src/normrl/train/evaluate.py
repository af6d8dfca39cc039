"""Evaluate a trained policy: adherence rate, episode length (and its ratio to the planner's
optimum where a planner exists), each norm's violation rate, over N seeded episodes.

The policy's environment may differ from the one it was trained in — that is the transfer
of an abstract policy (another grounding, the factory yard) — as long as the observation
and action layouts match; a mismatch is refused with a clear error.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable
from dataclasses import dataclass, replace
from importlib import import_module
from pathlib import Path
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from normrl.functional.shield import Shielded
from normrl.semantics.reference import VIOLATED
from normrl.train.checkpoint import (CheckpointError, check_against_run, load_checkpoint,
                                     read_header)
from normrl.train.config import TrainConfig
from normrl.train.masking import masked_logits
from normrl.train.networks import initial_memory, policy_step
from normrl.train.ppo import init_vmapped
from normrl.train.trainer import train, trainer_for


@dataclass(frozen=True)
class Evaluation:
    episodes: int
    adherence_rate: float
    mean_length: float
    mean_optimal_length: float | None
    length_ratio: float | None  # mean over adherent episodes of length / optimum
    norm_violation_rate: list[float]
    norms: list[str]

    def to_json(self) -> dict[str, Any]:
        return dict(self.__dict__)


def advance_episodes(episodes, new_obs, new_state, terminated, truncated, info):
    """One step of a batch of evaluation episodes ``(obs, state, done, length, ns, adheres)``
    that stay frozen once finished: the new observation, state and norm states where an
    episode was still running, its length one longer, and the adherence of its last step."""
    obs, state, done, length, ns, adheres = episodes

    def keep(new, old):
        return jnp.where(done.reshape(done.shape + (1,) * (new.ndim - 1)), old, new)

    return (keep(new_obs, obs), jax.tree.map(keep, new_state, state),
            done | terminated | truncated, length + (~done).astype(jnp.int32),
            keep(info["ns"], ns), jnp.where(done, adheres, info["adheres"]))

def load_policy(path: str | Path, seed: int | None = None) -> tuple[dict, TrainConfig, dict]:
    """The actor-critic parameters of one trial of a checkpoint (default: the trial with the
    best final adherence in its summary, else trial 0), its config and header. A checkpoint
    whose network, environment or institution differ from its run's config.json is refused."""
    config, runners, header = _load_run_checkpoint(path)
    if seed is None:
        seed = _best_seed(Path(path).parent, config.seeds)
    if not 0 <= seed < config.seeds:
        raise CheckpointError(f"trial {seed} does not exist; it has {config.seeds}", str(path))
    return jax.tree.map(lambda x: x[seed], runners.params), config, header


def load_trial_params(path: str | Path, seeds: int) -> tuple[dict, dict]:
    """Parameters for ``seeds`` trials from a checkpoint: trial i from trial i when it has as
    many, otherwise its best trial for all of them; and the header."""
    config, runners, header = _load_run_checkpoint(path)
    if config.seeds == seeds:
        return runners.params, header
    best = _best_seed(Path(path).parent, config.seeds)
    return jax.tree.map(lambda x: jnp.repeat(x[best][None], seeds, axis=0), runners.params), header


def _load_run_checkpoint(path: str | Path):
    header = read_header(path)
    check_against_run(path, header)
    config = TrainConfig.from_json(header["config"])
    runners, header = load_checkpoint(path, _runner_template(config), schema=True)
    return config, runners, header


def _runner_template(config: TrainConfig):
    trainer = trainer_for(config)
    return jax.eval_shape(lambda k: init_vmapped(trainer, k),
                          jax.vmap(jax.random.PRNGKey)(jnp.arange(config.seeds)))


def _best_seed(directory: Path, seeds: int) -> int:
    try:  # a missing or damaged summary only loses the choice of the best trial
        final = json.loads((directory / "summary.json").read_text()).get("final_adherence")
    except (OSError, ValueError, AttributeError):
        return 0
    if (isinstance(final, list) and len(final) == seeds
            and all(type(x) in (int, float) for x in final)):
        return int(np.argmax(final))
    return 0


def check_layout(env, header: dict, path: str | Path) -> None:
    if (env.observation_size, env.num_actions) != (header["observation_size"], header["num_actions"]):
        raise CheckpointError(
            f"the policy was trained on observations of size {header['observation_size']} and "
            f"{header['num_actions']} actions ({header.get('view')} view); this environment has "
            f"{env.observation_size} and {env.num_actions}. Only an abstract-view policy "
            "transfers, and only to an environment with the same abstract layout", str(path))


class MemoryPolicy(NamedTuple):
    """A policy with memory, as :func:`watch_episodes` plays it. A plain function
    ``act(obs[E], key, t) -> action[E]`` is a policy too (:func:`with_memory`)."""

    initial: Callable  # episodes -> the memory every episode starts with
    step: Callable  # (obs[E], key, t, memory) -> (action[E], memory)


def with_memory(act) -> MemoryPolicy:
    if isinstance(act, MemoryPolicy):
        return act
    return MemoryPolicy(lambda episodes: (), lambda obs, key, t, memory: (act(obs, key, t), ()))


def choose(logits: jax.Array, key: jax.Array, greedy: bool) -> jax.Array:
    return jnp.argmax(logits, -1) if greedy else jax.random.categorical(key, logits)


def network_policy(params: dict, greedy: bool = True, shielded_actions: int = 0) -> MemoryPolicy:
    """An actor-critic network's policy (recurrent or feed-forward): argmax or sampled. With
    ``shielded_actions`` (the action count) it plays a :func:`shielded_env`: the observation's
    last entries are the shield's mask, and masked actions are never chosen."""
    def step(obs, key, t, memory):
        obs, mask = split_mask(obs, shielded_actions)
        logits, _, memory = policy_step(params, obs, memory)
        return choose(masked_logits(logits, mask), key, greedy), memory
    return MemoryPolicy(lambda episodes: initial_memory(params, episodes), step)


def shielded_env(env):
    """``env`` with the one-step shield's mask (0/1, one per action) after its observation,
    for a policy that acts through the shield (:func:`network_policy`, :func:`split_mask`)."""
    return Shielded(env, observe=True)


def split_mask(obs: jax.Array, actions: int) -> tuple[jax.Array, Any]:
    """``(observation, mask)`` of a :func:`shielded_env`'s observation (``actions`` 0: the
    observation as it is and no mask)."""
    if not actions:
        return obs, ()
    return obs[..., :-actions], obs[..., -actions:] > 0.5


def plan_policy(plans: np.ndarray):
    """``act`` replaying fixed action sequences: ``plans[e, t]`` (padded past each plan's end)."""
    plans = jnp.asarray(plans, dtype=jnp.int32)

    def act(obs, key, t):
        return plans[:, jnp.minimum(t, plans.shape[1] - 1)]
    return act


def episode_keys(seed: int, episodes: int):
    """The reset key of each evaluation episode of ``seed``, and the key of their actions."""
    reset_key, run_key = jax.random.split(jax.random.PRNGKey(seed))
    return jax.random.split(reset_key, episodes), run_key


def initial_states(env, env_params, episodes: int, seed: int = 0):
    """The states the evaluation episodes of this seed start from."""
    keys, _ = episode_keys(seed, episodes)
    # one compiled program per environment object (run op by op, a vmapped reset compiles
    # each of its small ops)
    reset = getattr(env, "jit_batch_reset", None) or jax.jit(jax.vmap(env.reset, (0, None)))
    return reset(keys, env_params)[1]


def run_episodes(env, env_params, act, episodes: int, seed: int = 0, max_steps: int = 2000):
    """Play ``episodes`` episodes at once with ``act``; returns per-episode length, adherence,
    final norm states, and the initial states (for the planner)."""
    *results, _ = watch_episodes(env, env_params, act, episodes, seed, max_steps)
    return tuple(results)


class EpisodeWatch(NamedTuple):
    """What :func:`watch_episodes` collects besides its results, carried through the scan."""

    start: Callable  # (first obs, initial states) -> aux
    update: Callable  # (aux, t, live, obs, states, ended) -> aux, after step t of every episode


def watch_episodes(env, env_params, act, episodes: int, seed: int = 0, max_steps: int = 2000,
                   watch: EpisodeWatch | None = None):
    """:func:`run_episodes`, and ``watch``'s aux last. ``update`` sees each step's new
    observations and states; ``live`` marks the episodes still running before the step,
    ``ended`` those that ended at it."""
    if watch is None:
        watch = EpisodeWatch(lambda obs, state: (), lambda aux, *_: aux)
    policy = with_memory(act)

    def play_step(carry, inputs):
        obs, state, done, length, ns, adheres, aux, memory = carry
        key, t = inputs
        action_key, step_key = jax.random.split(key)
        action, memory = policy.step(obs, action_key, t, memory)
        new_obs, new_state, _, terminated, truncated, info = jax.vmap(
            env.step, in_axes=(0, 0, 0, None))(jax.random.split(step_key, episodes), state,
                                               action, env_params)
        aux = watch.update(aux, t, ~done, new_obs, new_state, terminated | truncated)
        obs, state, done, length, ns, adheres = advance_episodes(
            (obs, state, done, length, ns, adheres), new_obs, new_state, terminated, truncated,
            info)
        return (obs, state, done, length, ns, adheres, aux, memory), None

    @jax.jit
    def play():
        reset_keys, run_key = episode_keys(seed, episodes)
        obs, initial = jax.vmap(env.reset, in_axes=(0, None))(reset_keys, env_params)
        carry = (obs, initial, jnp.zeros(episodes, bool), jnp.zeros(episodes, jnp.int32),
                 jnp.zeros((episodes, env.monitor.num_norms), jnp.int8),
                 jnp.zeros(episodes, bool), watch.start(obs, initial), policy.initial(episodes))
        inputs = (jax.random.split(run_key, max_steps), jnp.arange(max_steps))
        (_, _, _, length, ns, adheres, aux, _), _ = jax.lax.scan(play_step, carry, inputs)
        return length, adheres, ns, initial, aux

    return play()


def evaluate(env, env_params, act, episodes: int = 100, seed: int = 0, greedy: bool = True,
             optimum=None, max_steps: int = 2000) -> Evaluation:
    """``act``: a policy (:func:`network_policy`, :func:`plan_policy`, any ``act(obs, key, t)``)
    or network parameters (then ``greedy`` picks argmax or sampling); ``optimum(initial_states)
    -> float[episodes]`` gives each episode's shortest adherent length (NaN where not planned)."""
    if isinstance(act, dict):
        act = network_policy(act, greedy)
    length, adheres, ns, initial = run_episodes(env, env_params, act, episodes, seed, max_steps)
    length, adheres, ns = np.asarray(length), np.asarray(adheres), np.asarray(ns)
    ratio = mean_optimal = None
    if optimum is not None:
        optimal = np.asarray(optimum(initial), dtype=np.float64)
        planned = ~np.isnan(optimal)
        mean_optimal = float(optimal[planned].mean()) if planned.any() else None
        both = adheres & planned
        if both.any():
            ratio = float(np.mean(length[both] / optimal[both]))
    return Evaluation(episodes, float(adheres.mean()), float(length.mean()), mean_optimal, ratio,
                      [float(x) for x in (ns == VIOLATED).mean(axis=0)],
                      [str(n) for n in env.institution.norms])


def evaluate_seeds(env, env_params, runners, episodes: int = 1000, seed: int = 1000,
                   max_steps: int = 2000) -> list[Evaluation]:
    """:func:`evaluate` of every trained seed's greedy policy, as :func:`normrl.train.train`
    returns the runners (the seeds on the leading axis of ``runners.params``); seed ``s``
    plays its episodes with seed ``seed + s``."""
    seeds = jax.tree_util.tree_leaves(runners.params)[0].shape[0]
    return [evaluate(env, env_params, jax.tree.map(lambda x, s=s: x[s], runners.params),
                     episodes, seed=seed + s, max_steps=max_steps) for s in range(seeds)]


def config_for(config: TrainConfig, **overrides) -> TrainConfig:
    """``config`` with the overrides that are not None. A policy moved to another environment
    without a Goods of its own takes that environment's default grounding, not the training
    one (the store's items are not in the factory yard)."""
    changes = {k: v for k, v in overrides.items() if v is not None}
    if changes.get("env", config.env) != config.env and "goods" not in changes:
        changes["goods"] = ()
    return replace(config, **changes)


def planner_optimum(env, env_params, limit: int | None = None):
    """``optimum(initial_states)`` using the environment's exact planner, or None if it has none.

    ``limit``: plan only the first ``limit`` episodes (planning is a host-side search)."""
    base = env.unwrapped  # a wrapper's episodes are its inner env's
    world = getattr(base, "env", base)  # the norm wrapper plans over its world's planner
    package = type(world).__module__.rsplit(".", 1)[0]
    try:
        shortest_plan = import_module(f"{package}.planner").shortest_plan
    except (ImportError, AttributeError):
        return None

    def optimum(states):
        count = jax.tree.leaves(states)[0].shape[0]
        lengths = np.full(count, np.nan)
        for i in range(count if limit is None else min(limit, count)):
            state = env.unwrapped_state(jax.tree.map(lambda x: x[i], states))
            lengths[i] = len(shortest_plan(base, env_params, state))
        return lengths

    return optimum


def example_main(description: str, make_env: Callable[[], tuple[Any, Any]],
                 config: TrainConfig, max_steps: int, argv: list[str] | None = None) -> None:
    """The ``main`` of a worked example (``examples/catch``, ``examples/knapsack``): train
    ``make_env()``'s environment with ``config`` (``--steps``, ``--seeds`` on the command line)
    and print each seed's training adherence over the last 10 updates and its greedy policy's
    adherence over 1000 fresh episodes of at most ``max_steps`` steps."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--steps", type=int, default=config.total_steps)
    parser.add_argument("--seeds", type=int, default=2)
    args = parser.parse_args(argv)
    env, params = make_env()
    runners, metrics = train(env, params, replace(config, total_steps=args.steps),
                             seeds=args.seeds)
    last = metrics["adherence_rate"][:, -10:].mean(axis=1)
    print("training adherence, last 10 updates, per seed:", [f"{float(a):.3f}" for a in last])
    print("greedy adherence, 1000 fresh episodes, per seed:",
          [f"{e.adherence_rate:.3f}" for e in evaluate_seeds(env, params, runners,
                                                               max_steps=max_steps)])
