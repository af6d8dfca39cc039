"""Independent PPO for environments with an agent axis (the market): one actor-critic per
agent, trained in parallel inside one jitted program, vmapped over seeds.

    trainer = IPPO(config, env, env_params)
    runner = trainer.init(key)                          # or init_vmapped(trainer, keys)
    runner, metrics = trainer.train_chunk(runner, n)    # n updates inside one lax.scan

Each agent's network sees only its own observation (``obs[:, a]``) and gets its own reward
(``reward[:, a]``); the joint action goes to the environment. Per agent the update is exactly
:class:`normrl.train.ppo.PPO`'s: its GAE, its networks and its clipped loss (``PPO._learn``),
vmapped over a leading agent axis of parameters, optimiser states and batches. So agents share
no weights and no gradients, only the trajectory (paper, Experiment 5). Padded actions (the
seller has 7 standard actions, the buyer 8) do nothing, like the abstract view's acts that
ground no behavior of an agent, and are left to the policy to ignore.

With ``config.shield`` the agents act through the one-step shield over joint actions, drawn
agent by agent (:mod:`normrl.train.joint_shield`); each agent's masked logits are −∞ in its
sampling and its loss. :func:`normrl.train.ippo_evaluate.evaluate_agents` plays the trained
policies with the shield and without it.

:func:`normrl.experiments.exp5.run_exp5` trains both robots of ``Market-v0`` over seeds and
writes per-agent curves.
"""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from normrl.functional.base import batch_step_autoreset
from normrl.envs.log import logged
from normrl.errors import NormrlError
from normrl.functional.shield import step_keys
from normrl.train import masking
from normrl.train.config import TrainConfig
from normrl.train.devices import seed_mesh, shard_over_seeds
from normrl.train.joint_shield import choose_joint, joint_masks, joint_shield
from normrl.train.networks import apply_mlp, init_actor_critic

# the vmapped entry points only call trainer.init / trainer.train_chunk: they serve IPPO as well
from normrl.train.ppo import (
    PPO,
    Runner,
    Transition,
    add_ended_episodes,
    committed_violations,
    gae,
    init_vmapped,
    train_chunk_vmapped,
    zero_stats,
)


class MultiRunner(NamedTuple):
    params: Any  # actor-critic pytree with a leading agent axis A
    opt_state: Any  # leading agent axis A
    env_state: Any
    obs: jax.Array  # float32[E, A, D]
    key: jax.Array
    update: jax.Array  # int32


def _agent_major(x: jax.Array) -> jax.Array:
    """[E, A, ...] -> [A, E, ...]: the agent axis in front, where the vmaps expect it."""
    return jnp.swapaxes(x, 0, 1)


class IPPO:
    """``shared=False``: one network per agent. ``shared=True``: one network for all agents,
    with a one-hot of the agent (its role) appended to its observation, trained on every
    agent's samples as one batch."""

    def __init__(self, config: TrainConfig, env, env_params, reset_ratio: int = 1,
                 shared: bool = False):
        if config.recurrent:
            raise NormrlError("--recurrent is for single-agent training; the multi-agent "
                              "trainer (Exp 5) has feed-forward policies only")
        if config.novelty:
            raise NormrlError("--novelty is for single-agent training; the multi-agent "
                              "trainer (Exp 5) pays no exploration bonus")
        if config.late_fraction:
            raise NormrlError("--late-fraction is for single-agent training; the multi-agent "
                              "trainer (Exp 5) keeps one discount and step penalty")
        if config.cost_limit:
            raise NormrlError("--cost-limit is for single-agent training: the market's costs "
                              "belong to the joint trajectory (equals binds both robots' acts), "
                              "so one agent's Lagrange multiplier would price the other's "
                              "violations; train the agents with --shield instead")

        name, env = type(env).__name__, logged(env)
        self.config, self.env, self.env_params, self.env_name = config, env, env_params, name
        # the shield steps the logged env, whose state the runner holds; errors name the env
        self.shield = joint_shield(env, env_params, name) if config.shield else None
        self.num_agents = int(env.num_agents)
        self.reset_ratio, self.shared = reset_ratio, shared
        self.input_size = env.observation_size + (self.num_agents if shared else 0)
        # a single-agent PPO supplies the optimiser and the update; shared, it sees A times
        # the environments per update (same number of updates, so the same LR schedule)
        a = self.num_agents if shared else 1
        self.ppo = PPO(dataclasses.replace(config, num_envs=config.num_envs * a, shield=False,
                                           total_steps=config.total_steps * a), env, env_params)

    def init(self, key: jax.Array) -> MultiRunner:
        c, env = self.config, self.env
        key, net_key, env_key = jax.random.split(key, 3)
        init = lambda k: init_actor_critic(k, self.input_size, env.num_actions, c.hidden)
        if self.shared:
            params = init(net_key)
            opt_state = self.ppo.optimizer.init(params)
        else:
            params = jax.vmap(init)(jax.random.split(net_key, self.num_agents))
            opt_state = jax.vmap(self.ppo.optimizer.init)(params)
        obs, env_state = jax.vmap(env.reset, in_axes=(0, None))(
            jax.random.split(env_key, c.num_envs), self.env_params)
        return MultiRunner(params, opt_state, env_state, obs, key, jnp.int32(0))

    def _inputs(self, obs: jax.Array) -> jax.Array:
        """[E, A, D] -> [A, E, D'] network inputs: own observation (+ role one-hot, shared)."""
        x = _agent_major(obs)
        if not self.shared:
            return x
        role = jnp.broadcast_to(jnp.eye(self.num_agents, dtype=x.dtype)[:, None, :],
                                x.shape[:2] + (self.num_agents,))
        return jnp.concatenate([x, role], axis=-1)

    def _head(self, part: str, params, inputs: jax.Array) -> jax.Array:
        """The ``"actor"`` or ``"critic"`` network of each agent on its inputs [A, ..., D']."""
        network = lambda p, x: apply_mlp(p[part], x, self.config.precision)
        if self.shared:
            return network(params, inputs)
        return jax.vmap(network)(params, inputs)

    def _learn(self, runner: MultiRunner, batch: Transition, advantages, targets):
        """PPO's own update, per agent (vmapped) or on all agents' samples (shared)."""
        key, learn_key = jax.random.split(runner.key)
        if self.shared:
            # [A, T, E, ...] -> [T, A * E, ...]: the agents are extra environments
            merge = lambda x: jnp.swapaxes(x, 0, 1).reshape(
                (x.shape[1], -1) + x.shape[3:])
            state = Runner(runner.params, runner.opt_state, None, None, learn_key,
                           runner.update)
            state, losses = self.ppo._learn(state, *jax.tree.map(
                merge, (batch, advantages, targets)))
            losses = jax.tree.map(lambda v: jnp.broadcast_to(v, (self.num_agents,)), losses)
        else:
            state = Runner(runner.params, runner.opt_state, None, None,
                           jax.random.split(learn_key, self.num_agents),
                           jnp.broadcast_to(runner.update, (self.num_agents,)))
            state, losses = jax.vmap(self.ppo._learn)(state, batch, advantages, targets)
        return runner._replace(params=state.params, opt_state=state.opt_state, key=key), losses

    def update(self, runner: MultiRunner, _=None):
        c, env = self.config, self.env
        num_norms = self.ppo._num_norms((self.num_agents,))
        zero = dict(zero_stats(num_norms, (self.num_agents,)),
                    violations=jnp.zeros(num_norms, jnp.int32), shield_fallbacks=jnp.int32(0))

        def one_step(carry, _):
            runner, stats = carry
            key, action_key, step_key = jax.random.split(runner.key, 3)
            inputs = self._inputs(runner.obs)
            logits = self._head("actor", runner.params, inputs)
            if self.shield is None:
                action, mask = jax.random.categorical(action_key, logits), ()  # [A, E]
            else:  # masks computed with the keys the step below uses
                allowed, fallback = joint_masks(self.shield, step_keys(step_key, c.num_envs),
                                                runner.env_state, self.env_params)
                action, mask = choose_joint(logits, allowed, action_key)
                stats = dict(stats, shield_fallbacks=stats["shield_fallbacks"] + fallback.sum())
            log_prob = jnp.take_along_axis(masking.log_policy(logits, mask), action[..., None],
                                           -1)[..., 0]
            obs, env_state, reward, terminated, truncated, info = batch_step_autoreset(
                env, step_key, runner.env_state, action.T, self.env_params,
                reset_ratio=self.reset_ratio)
            reward = reward.astype(jnp.float32)  # [E, A]
            done = terminated | truncated
            # the values come after the scan, in one critic pass (as in PPO.update)
            transition = Transition(inputs, action, log_prob, None, reward.T,
                                    jnp.broadcast_to(done, action.shape), mask=mask)
            stats = add_ended_episodes(stats, info)
            committed = committed_violations(env, runner.env_state, info, done)
            stats = dict(stats, violations=stats["violations"] + committed.sum(0))
            runner = runner._replace(env_state=env_state, obs=obs, key=key)
            return (runner, stats), transition

        (runner, stats), batch = jax.lax.scan(one_step, (runner, zero), None, c.num_steps)
        batch = jax.tree.map(_agent_major, batch)  # [T, A, E] -> [A, T, E]
        values = self._head("critic", runner.params, jnp.concatenate(
            [batch.obs, self._inputs(runner.obs)[:, None]], axis=1))[..., 0]  # [A, T + 1, E]
        batch, last_value = batch._replace(value=values[:, :-1]), values[:, -1]
        advantages, targets = jax.vmap(gae, (0, 0, None, None))(batch, last_value, c.gamma,
                                                                c.gae_lambda)
        runner, losses = self._learn(runner, batch, advantages, targets)
        count = jnp.maximum(stats["episodes"], 1.0)
        metrics = {
            "episodes": stats["episodes"],
            "episode_return": stats["return"] / count,  # [A]
            "episode_length": stats["length"] / count,
            "adherence_rate": stats["adherence"] / count,  # joint: the trajectory adheres
            "norm_fulfilled": stats["fulfilled"] / count,
            "norm_violated": stats["violated"] / count,
            # counts in the update's steps: violations committed (per norm), shield fallbacks
            "training_violations": stats["violations"],
            "shield_fallbacks": stats["shield_fallbacks"],
            **losses,  # each [A]
        }
        return runner._replace(update=runner.update + 1), metrics

    def train_chunk(self, runner: MultiRunner, num_updates: int):
        return jax.lax.scan(self.update, runner, None, num_updates)

    def train(self, key: jax.Array):
        return self.train_chunk(self.init(key), self.config.num_updates)


COUNTS = ("episodes", "training_violations", "shield_fallbacks")
"""Metrics that are counts: a chunk's row sums its updates' (the rest are means)."""


def train_seeds(config: TrainConfig, env, env_params, seeds: int, chunks: int = 10,
                reset_ratio: int = 1, shared: bool = False
                ) -> tuple[MultiRunner, dict[str, np.ndarray]]:
    """Every seed at once; metrics ``[chunks, seeds, ...]``: per chunk of updates, the
    :data:`COUNTS` summed and every other metric averaged over the chunk's episodes."""
    trainer = IPPO(config, env, env_params, reset_ratio, shared)
    keys = jax.random.split(jax.random.key(config.seed), seeds)
    mesh = seed_mesh(seeds)  # the seeds split over the CPU devices, as PPO's are
    runners = shard_over_seeds(init_vmapped(trainer, keys), mesh)
    per_chunk = max(1, config.num_updates // chunks)
    rows: list[dict[str, np.ndarray]] = []
    for _ in range(max(1, config.num_updates // per_chunk)):
        runners, metrics = train_chunk_vmapped(trainer, runners, per_chunk, mesh)
        # the chunk's updates pooled by episodes, so one update's few episodes do not
        # dominate; counts are summed
        weights = np.asarray(metrics["episodes"])  # [S, U]
        rows.append({k: np.asarray(v).sum(1) if k in COUNTS else _pooled(np.asarray(v), weights)
                     for k, v in metrics.items()})
    return runners, {k: np.stack([r[k] for r in rows]) for k in rows[0]}


def _pooled(values: np.ndarray, episodes: np.ndarray) -> np.ndarray:
    """Mean over a chunk's updates (axis 1), weighted by the episodes each one finished."""
    w = episodes.reshape(episodes.shape + (1,) * (values.ndim - 2))
    total = np.maximum(w.sum(axis=1), 1e-9)
    return (values * w).sum(axis=1) / total if values.ndim >= 2 else values
