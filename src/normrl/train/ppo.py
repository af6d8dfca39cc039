"""PPO in JAX (PureJaxRL style): a training run is one jit-compiled function of a key.

    runners, metrics = normrl.train.train(env, env_params, config, seeds=2)   # any env

    trainer = PPO(config, env, env_params)              # any functional environment
    runner = trainer.init(key)                          # or jax.vmap(trainer.init)(keys)
    runner, metrics = trainer.train_chunk(runner, n)    # n updates inside one lax.scan
    runner, metrics = trainer.train(key)                # the whole run

Seeds are a leading axis: :func:`vmapped` runs many trials as one program. Each update
rolls out ``num_envs × num_steps`` steps with auto-reset, computes GAE, and runs
``epochs`` passes of shuffled minibatches. Episode end by the time limit is treated as
termination (no bootstrap); with a 2000-step limit and a 1e-4 step penalty the bias is
negligible and it keeps the rollout free of a second critic pass.

The trainer knows no norms: it reads obs, reward and done; the episodes' return and length
come from a :class:`~normrl.envs.log.LogWrapper`, and whatever per-episode norm statistics the
environment's ``info`` holds at an episode's end (``adheres``, each norm's state ``ns``, as
:func:`normrl.wrap` gives them) are averaged into the metrics.
"""

from __future__ import annotations

from functools import partial
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import optax
from jax.sharding import PartitionSpec

from normrl.functional.base import batch_step_autoreset
from normrl.envs.log import logged
from normrl.functional.shield import Shield, norm_states, step_costs, step_keys
from normrl.semantics.reference import FULFILLED, VIOLATED
from normrl.train import lagrangian, late, masking, novelty
from normrl.train.advantages import gae  # noqa: F401 - ippo and ppo_recurrent import it from here
from normrl.train.config import TrainConfig
from normrl.train.networks import actor_critic, apply_mlp, init_actor_critic, init_mlp
from normrl.train.shuffle import shuffled_indices


class Runner(NamedTuple):
    params: Any
    opt_state: Any
    env_state: Any
    obs: jax.Array
    key: jax.Array
    update: jax.Array  # int32: updates done
    # a recurrent policy's state (:mod:`normrl.train.ppo_recurrent`); empty pytrees otherwise,
    # so a feed-forward run's checkpoints hold the same arrays as before these fields
    memory: Any = ()  # float32[E, M]: the memory the next step starts from
    first: Any = ()  # bool[E]: the current observation starts an episode
    constraint: Any = ()  # PPO-Lagrangian (--cost-limit): a lagrangian.Constraint
    novelty: Any = ()  # --novelty: int32[2 ** novelty.BITS], the trial's visits per hash


class Transition(NamedTuple):
    obs: jax.Array
    action: jax.Array
    log_prob: jax.Array
    value: jax.Array
    reward: jax.Array
    done: jax.Array
    first: Any = ()  # recurrent runs: the step starts an episode (its memory is zeroed)
    mask: Any = ()  # --shield: bool[A], the actions the shield allowed
    cost: Any = ()  # --cost-limit: float32[K], the step's costs
    cost_target: Any = ()  # --cost-limit: float32[K], the cost critic's targets


def _scalar_reward(reward: jax.Array) -> jax.Array:
    # single-agent environments may report reward per agent with one agent
    return reward.reshape(reward.shape[:1] + (-1,))[:, 0] if reward.ndim > 1 else reward


class PPO:
    def __init__(self, config: TrainConfig, env, env_params):
        self.config = config
        self.env = logged(env)
        self.env_params = env_params
        c = config
        late.check_env_params(c, env_params, type(env).__name__)
        schedule = (optax.linear_schedule(c.lr, 0.0, c.num_updates * c.epochs * c.num_minibatches)
                    if c.anneal_lr else c.lr)
        self.optimizer = optax.flatten(optax.chain(optax.clip_by_global_norm(c.max_grad_norm),
                                                   optax.adam(schedule, eps=1e-5)))
        self.shield = None
        if c.shield:
            # it steps the logged env, whose state the runner holds; errors name the env given
            self.shield = Shield(self.env, env_params, name=type(env).__name__)
        self.novelty = novelty.projection(self.env.observation_size) if c.novelty else None
        self.cost_weights = None
        if c.cost_limit:
            weights, limits = lagrangian.cost_weights(c.cost_limit, self._num_norms())
            self.cost_weights, self.cost_limits = jnp.asarray(weights), jnp.asarray(limits)

    # ---- setup -------------------------------------------------------------------------
    def init(self, key: jax.Array) -> Runner:
        c = self.config
        if self.cost_weights is None:
            return self._new_runner(key, lambda k: init_actor_critic(
                k, self.env.observation_size, self.env.num_actions, c.hidden))

        def with_cost_critic(k):
            params = init_actor_critic(k, self.env.observation_size, self.env.num_actions,
                                       c.hidden)
            sizes = [self.env.observation_size, *c.hidden, self.cost_weights.shape[0]]
            return dict(params, cost_critic=init_mlp(jax.random.fold_in(k, 1), sizes, 1.0))

        return self._new_runner(key, with_cost_critic, constraint=lagrangian.init(
            c.num_envs, self.cost_weights.shape[0]))

    def _new_runner(self, key: jax.Array, init_params, **policy_state) -> Runner:
        c = self.config
        key, net_key, env_key = jax.random.split(key, 3)
        params = init_params(net_key)
        obs, env_state = jax.vmap(self.env.reset, in_axes=(0, None))(
            jax.random.split(env_key, c.num_envs), self.env_params)
        if self.novelty is not None:
            policy_state = dict(policy_state, novelty=novelty.init())
        return Runner(params, self.optimizer.init(params), env_state, obs, key,
                      jnp.int32(0), **policy_state)

    # ---- one update ----------------------------------------------------------------------
    def update(self, runner: Runner, _=None):
        c = self.config
        zero_stats = self._zero_stats()

        def one_step(carry, _):
            runner, stats = carry
            key, action_key, step_key = jax.random.split(runner.key, 3)
            mask, stats = self._shield_mask(runner, stats, step_key)
            logits = masking.masked_logits(
                apply_mlp(runner.params["actor"], runner.obs, c.precision), mask)
            action = jax.random.categorical(action_key, logits)
            log_prob = jnp.take_along_axis(jax.nn.log_softmax(logits), action[:, None], 1)[:, 0]
            after, stats, reward, done, cost = self._env_step_costs(runner, stats, step_key,
                                                                    action)
            # no value yet: it comes after the scan, in one batched critic pass over every
            # observation (None is an empty pytree, so the scan stacks nothing for it)
            transition = Transition(runner.obs, action, log_prob, None, reward, done,
                                    mask=mask, cost=cost)
            return (after._replace(key=key), stats), transition

        (runner, stats), batch = jax.lax.scan(one_step, (runner, zero_stats), None, c.num_steps)
        values = apply_mlp(runner.params["critic"], jnp.concatenate([batch.obs, runner.obs[None]]),
                           c.precision)[..., 0]
        batch, last_value = batch._replace(value=values[:-1]), values[-1]
        gamma = late.gamma_at(c, runner.update)
        advantages, targets = gae(batch, last_value, gamma, c.gae_lambda)
        runner, batch, advantages = self._constrain(runner, stats, batch, advantages, gamma)
        runner, losses = self._learn(runner, batch, advantages, targets)
        metrics = dict(update_metrics(stats, losses), **self._norm_metrics(runner, stats))
        return runner._replace(update=runner.update + 1), metrics

    def _env_step(self, runner: Runner, stats: dict, key: jax.Array, action: jax.Array):
        """Step every environment (auto-reset) and count the episodes that ended:
        ``(runner, stats, reward[E], done[E])``."""
        return self._env_step_costs(runner, stats, key, action)[:4]

    def _env_step_costs(self, runner: Runner, stats: dict, key: jax.Array, action: jax.Array):
        """:meth:`_env_step` and the step's costs (float32[E, K] with --cost-limit, else ())."""
        obs, env_state, reward, terminated, truncated, info = batch_step_autoreset(
            self.env, key, runner.env_state, action,
            late.env_params_at(self.config, self.env_params, runner.update),
            self.config.reset_ratio)
        reward = _scalar_reward(reward).astype(jnp.float32)
        done = terminated | truncated
        stats = add_ended_episodes(stats, info)
        committed = committed_violations(self.env, runner.env_state, info, done)
        stats = dict(stats, violations=stats["violations"] + committed.sum(0))
        cost, constraint = (), runner.constraint
        if self.cost_weights is not None:
            cost = committed.astype(jnp.float32) @ self.cost_weights.T
            episode_cost = constraint.episode_cost + cost
            stats["cost"] = stats["cost"] + (episode_cost * done[:, None]).sum(0)
            constraint = constraint._replace(
                episode_cost=jnp.where(done[:, None], 0.0, episode_cost))
        runner = runner._replace(env_state=env_state, obs=obs, constraint=constraint)
        if self.novelty is not None:  # the observation each step reached, before any reset
            bonus, counts = novelty.update(runner.novelty, self.novelty, info["final_obs"],
                                           self.config.novelty)
            reward, runner = reward + bonus, runner._replace(novelty=counts)
        return runner, stats, reward, done, cost

    def _shield_mask(self, runner: Runner, stats: dict, key: jax.Array):
        """The shield's mask (bool[E, A]) of every environment's state, computed with the keys
        their step will use, and the count of steps where it had to allow all; () unshielded."""
        if self.shield is None:
            return (), stats
        mask, fallback = jax.vmap(self.shield.mask, (0, 0, None))(
            step_keys(key, self.config.num_envs), runner.env_state, self.env_params)
        return mask, dict(stats, shield_fallbacks=stats["shield_fallbacks"] + fallback.sum())

    def _constrain(self, runner: Runner, stats: dict, batch: Transition, advantages, gamma):
        """PPO-Lagrangian (--cost-limit): the multiplier updated from the episodes that ended,
        the cost critic's targets in the batch, the penalised advantages."""
        if self.cost_weights is None:
            return runner, batch, advantages
        c = self.config
        values = apply_mlp(runner.params["cost_critic"],
                           jnp.concatenate([batch.obs, runner.obs[None]]), c.precision)
        cost_adv, cost_targets = lagrangian.cost_gae(batch.cost, values[:-1], batch.done,
                                                     values[-1], gamma, c.gae_lambda)
        episodes = stats["episodes"]
        multiplier = lagrangian.update_multiplier(
            runner.constraint.multiplier, stats["cost"] / jnp.maximum(episodes, 1.0),
            self.cost_limits, c.lagrangian_lr, episodes)
        runner = runner._replace(constraint=runner.constraint._replace(multiplier=multiplier))
        advantages = lagrangian.penalised_advantage(advantages, cost_adv, multiplier)
        return runner, batch._replace(cost_target=cost_targets), advantages

    def _norm_metrics(self, runner: Runner, stats: dict) -> dict:
        """Violations committed in the update's steps (per norm), shield fallbacks, and with
        --cost-limit the episodes' mean cost and the multiplier."""
        out = {"training_violations": stats["violations"],
               "shield_fallbacks": stats["shield_fallbacks"]}
        if self.cost_weights is not None:
            out["episode_cost"] = stats["cost"] / jnp.maximum(stats["episodes"], 1.0)
            out["lagrange_multiplier"] = runner.constraint.multiplier
        return out

    def _zero_stats(self) -> dict:
        num_norms = self._num_norms()
        stats = dict(zero_stats(num_norms), violations=jnp.zeros(num_norms, jnp.int32),
                     shield_fallbacks=jnp.int32(0))
        if self.cost_weights is not None:
            stats["cost"] = jnp.zeros(self.cost_weights.shape[0])
        return stats

    def _entropy_coef(self, runner: Runner):
        c = self.config
        if c.anneal_entropy:
            return c.entropy * (1.0 - runner.update.astype(jnp.float32) / c.num_updates)
        return c.entropy

    def _num_norms(self, action_shape: tuple[int, ...] = ()) -> int:
        """The length of ``info["ns"]`` (0 when the environment reports no norms)."""
        return info_norms(self.env, self.env_params, action_shape)

    def _learn(self, runner: Runner, batch: Transition, advantages, targets):
        c = self.config
        entropy_coef = self._entropy_coef(runner)
        flat = jax.tree.map(lambda x: x.reshape((c.batch_size,) + x.shape[2:]),
                            (batch, advantages, targets))

        def loss_fn(params, minibatch):
            (tr, adv, target) = minibatch
            logits, value = actor_critic(params, tr.obs, c.precision)
            total, info = ppo_loss(c, entropy_coef, logits, value, tr, adv, target)
            if self.cost_weights is None:
                return total, info
            cost_loss = lagrangian.cost_value_loss(
                apply_mlp(params["cost_critic"], tr.obs, c.precision), tr.cost_target)
            return total + c.value_coef * cost_loss, dict(info, cost_value_loss=cost_loss)

        return self._run_epochs(runner, flat, loss_fn)

    def _run_epochs(self, runner: Runner, data, loss_fn):
        """``epochs`` passes over ``data``, whose leading axis (samples, or whole
        environments' rollouts) is shuffled and cut into ``num_minibatches`` minibatches."""
        c = self.config
        count = jax.tree.leaves(data)[0].shape[0]

        def minibatch_step(carry, minibatch):
            params, opt_state = carry
            grads, info = jax.grad(loss_fn, has_aux=True)(params, minibatch)
            updates, opt_state = self.optimizer.update(grads, opt_state, params)
            return (optax.apply_updates(params, updates), opt_state), info

        def epoch(carry, key):
            order = shuffled_indices(key, count)
            shuffled = jax.tree.map(
                lambda x: x[order].reshape((c.num_minibatches, count // c.num_minibatches)
                                           + x.shape[1:]), data)
            return jax.lax.scan(minibatch_step, carry, shuffled)

        key, epoch_key = jax.random.split(runner.key)
        (params, opt_state), info = jax.lax.scan(
            epoch, (runner.params, runner.opt_state), jax.random.split(epoch_key, c.epochs))
        losses = jax.tree.map(jnp.mean, info)
        return runner._replace(params=params, opt_state=opt_state, key=key), losses

    # ---- whole runs ------------------------------------------------------------------------
    def train_chunk(self, runner: Runner, num_updates: int):
        return jax.lax.scan(self.update, runner, None, num_updates)

    def train(self, key: jax.Array):
        return self.train_chunk(self.init(key), self.config.num_updates)


def ppo_loss(c: TrainConfig, entropy_coef, logits, value, tr: Transition, adv, target):
    """The clipped PPO objective of a minibatch (any leading shape), and its diagnostics."""
    log_probs = masking.log_policy(logits, tr.mask)
    log_prob = jnp.take_along_axis(log_probs, tr.action[..., None], -1)[..., 0]
    ratio = jnp.exp(log_prob - tr.log_prob)
    adv = (adv - adv.mean()) / (adv.std() + 1e-8)
    policy_loss = -jnp.minimum(ratio * adv, jnp.clip(ratio, 1 - c.clip, 1 + c.clip) * adv).mean()
    value_clipped = tr.value + jnp.clip(value - tr.value, -c.clip, c.clip)
    value_loss = 0.5 * jnp.maximum((value - target) ** 2, (value_clipped - target) ** 2).mean()
    entropy = masking.entropy(log_probs).mean()
    total = policy_loss + c.value_coef * value_loss - entropy_coef * entropy
    approx_kl = ((ratio - 1) - jnp.log(ratio)).mean()
    return total, {"policy_loss": policy_loss, "value_loss": value_loss,
                   "entropy": entropy, "approx_kl": approx_kl}


def update_metrics(stats: dict, losses: dict) -> dict:
    """An update's metrics: the means of the episodes that ended in it, and the losses."""
    count = jnp.maximum(stats["episodes"], 1.0)
    return {
        "episodes": stats["episodes"],
        "episode_return": stats["return"] / count,
        "episode_length": stats["length"] / count,
        "adherence_rate": stats["adherence"] / count,
        "norm_fulfilled": stats["fulfilled"] / count,
        "norm_violated": stats["violated"] / count,
        **losses,
    }


def info_norms(env, env_params, action_shape: tuple[int, ...] = ()) -> int:
    """How many norm states ``env``'s step reports in ``info["ns"]``, from its shapes alone."""
    key = jax.random.key(0)
    _, state = jax.eval_shape(env.reset, key, env_params)
    action = jax.ShapeDtypeStruct(action_shape, jnp.int32)
    info = jax.eval_shape(env.step, key, state, action, env_params)[-1]
    return int(info["ns"].shape[-1]) if "ns" in info else 0


def committed_violations(env, states_before, info: dict, done: jax.Array) -> jax.Array:
    """int32[E, N]: the violations each environment's step committed, per norm (``info`` of
    the batched step from ``states_before``)."""
    before = norm_states(env, states_before)
    if "ns" not in info:  # an environment without norms commits no violation
        return jnp.zeros(done.shape + (0,), jnp.int32)
    if before is None:  # a state without norm states: the episode's violations at its end
        return ((info["ns"] == VIOLATED) & done[:, None]).astype(jnp.int32)
    return step_costs(before, info["ns"])


def zero_stats(num_norms: int, return_shape: tuple[int, ...] = ()) -> dict:
    return {"episodes": jnp.float32(0), "return": jnp.zeros(return_shape, jnp.float32),
            "length": jnp.float32(0), "adherence": jnp.float32(0),
            "fulfilled": jnp.zeros(num_norms), "violated": jnp.zeros(num_norms)}


def add_ended_episodes(stats: dict, info: dict) -> dict:
    """Add the episodes that ended this step (a :class:`~normrl.envs.log.LogWrapper`'s
    ``info``, batched [E]) to the running sums of an update's metrics. Their return is [E]
    (one agent) or [E, A] (summed per agent); ``adheres`` and ``ns`` count where the info has
    them."""
    ended = info["returned_episode"].astype(jnp.float32)
    episode_return = info["episode_return"]
    per_env = ended.reshape(ended.shape + (1,) * (episode_return.ndim - 1))
    stats = dict(stats,
                 episodes=stats["episodes"] + ended.sum(),
                 length=stats["length"] + (info["episode_length"] * ended).sum())
    stats["return"] = stats["return"] + (episode_return * per_env).sum(0)
    if "adheres" in info:
        stats["adherence"] = stats["adherence"] + (info["adheres"] * ended).sum()
    if "ns" in info:
        ns = info["ns"]
        stats["fulfilled"] = stats["fulfilled"] + ((ns == FULFILLED) * ended[:, None]).sum(0)
        stats["violated"] = stats["violated"] + ((ns == VIOLATED) * ended[:, None]).sum(0)
    return stats


def over_seeds(fn, *args):
    """``jax.vmap(fn)(*args)`` over the leading seed axis; one seed runs unbatched (a vmap of
    size 1 turns every matmul into a batched one, which XLA's CPU backend runs ~20% slower)."""
    if jax.tree.leaves(args)[0].shape[0] == 1:
        squeezed = jax.tree.map(lambda x: x[0], args)
        return jax.tree.map(lambda x: x[None], fn(*squeezed))
    return jax.vmap(fn)(*args)


@partial(jax.jit, static_argnums=(0, 2, 3))
def train_chunk_vmapped(trainer: PPO, runners: Runner, num_updates: int, mesh=None):
    """``num_updates`` updates of every trial at once (a leading seed axis on ``runners``).
    With a ``mesh`` (:func:`normrl.train.devices.seed_mesh`) each of its devices runs its
    share of the trials, all at once; the trials share nothing, so nothing is exchanged."""
    def chunk(local):
        return over_seeds(lambda r: trainer.train_chunk(r, num_updates), local)

    if mesh is None:
        return chunk(runners)
    # check_vma off: a scan carry that starts as a constant (zeros) and becomes per-trial
    # data would otherwise be refused as changing type; no value here crosses devices
    return jax.shard_map(chunk, mesh=mesh, in_specs=PartitionSpec("seed"),
                         out_specs=PartitionSpec("seed"), check_vma=False)(runners)


@partial(jax.jit, static_argnums=0)
def init_vmapped(trainer: PPO, keys: jax.Array) -> Runner:
    return over_seeds(trainer.init, keys)
