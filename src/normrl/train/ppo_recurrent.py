"""PPO with a recurrent (GRU) policy: ``--recurrent UNITS``.

The rollout carries each environment's GRU state and zeroes it where an episode starts. The
update replays each environment's rollout from the state it started with, so minibatches
are whole environments (``minibatch_size / num_steps`` of them), not shuffled steps, and
the gradient flows back through the rollout's ``num_steps`` steps (truncated BPTT). The
rest (GAE, the clipped objective, metrics, checkpoints) is :class:`normrl.train.ppo.PPO`'s.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import optax

from normrl.train.networks import (
    init_recurrent_actor_critic,
    policy_step,
    recurrent_sequence,
)
from normrl.train.ppo import (
    PPO,
    Runner,
    Transition,
    _scalar_reward,
    add_ended_episodes,
    gae,
    ppo_loss,
    update_metrics,
)
from normrl.train.shuffle import shuffled_indices


class RecurrentPPO(PPO):
    def init(self, key: jax.Array) -> Runner:
        c = self.config
        key, net_key, env_key = jax.random.split(key, 3)
        params = init_recurrent_actor_critic(net_key, self.env.observation_size,
                                             self.env.num_actions, c.hidden, c.recurrent)
        obs, env_state = jax.vmap(self.env.reset, in_axes=(0, None))(
            jax.random.split(env_key, c.num_envs), self.env_params)
        return Runner(params, self.optimizer.init(params), env_state, obs, key,
                      jnp.int32(0), jnp.zeros(c.num_envs, jnp.float32),
                      jnp.zeros(c.num_envs, jnp.int32),
                      memory=jnp.zeros((c.num_envs, c.recurrent), jnp.float32),
                      first=jnp.ones(c.num_envs, bool))

    def update(self, runner: Runner, _=None):
        from normrl.envs.base import batch_step_autoreset

        c, env = self.config, self.env

        def one_step(carry, _):
            runner, stats = carry
            key, action_key, step_key = jax.random.split(runner.key, 3)
            memory = jnp.where(runner.first[:, None], 0.0, runner.memory)
            logits, value, memory = policy_step(runner.params, runner.obs, memory, c.precision)
            action = jax.random.categorical(action_key, logits)
            log_prob = jnp.take_along_axis(jax.nn.log_softmax(logits), action[:, None], 1)[:, 0]
            obs, env_state, reward, terminated, truncated, info = batch_step_autoreset(
                env, step_key, runner.env_state, action, self.env_params, c.reset_ratio)
            reward = _scalar_reward(reward).astype(jnp.float32)
            done = terminated | truncated
            transition = Transition(runner.obs, action, log_prob, value, reward, done,
                                    runner.first)
            ep_return = runner.episode_return + reward
            ep_length = runner.episode_length + 1
            stats = add_ended_episodes(stats, done, ep_return, ep_length, info)
            runner = runner._replace(env_state=env_state, obs=obs, key=key, memory=memory,
                                     first=done,
                                     episode_return=jnp.where(done, 0.0, ep_return),
                                     episode_length=jnp.where(done, 0, ep_length))
            return (runner, stats), transition

        start_memory = runner.memory
        (runner, stats), batch = jax.lax.scan(one_step, (runner, self._zero_stats()), None,
                                              c.num_steps)
        last_memory = jnp.where(runner.first[:, None], 0.0, runner.memory)
        _, last_value, _ = policy_step(runner.params, runner.obs, last_memory, c.precision)
        advantages, targets = gae(batch, last_value, c.gamma, c.gae_lambda)
        runner, losses = self._learn_sequences(runner, batch, advantages, targets, start_memory)
        return runner._replace(update=runner.update + 1), update_metrics(stats, losses)

    def _learn_sequences(self, runner: Runner, batch: Transition, advantages, targets,
                         start_memory):
        c = self.config
        entropy_coef = self._entropy_coef(runner)
        envs_per_minibatch = c.minibatch_size // c.num_steps
        # environments first: [E, T, ...], so that a minibatch is a block of environments
        by_env = jax.tree.map(lambda x: jnp.swapaxes(x, 0, 1), (batch, advantages, targets))

        def loss_fn(params, minibatch):
            (tr, adv, target), memory = minibatch
            tr, adv, target = jax.tree.map(lambda x: jnp.swapaxes(x, 0, 1), (tr, adv, target))
            logits, value = recurrent_sequence(params, tr.obs, tr.first, memory, c.precision)
            return ppo_loss(c, entropy_coef, logits, value, tr, adv, target)

        def minibatch_step(carry, minibatch):
            params, opt_state = carry
            grads, info = jax.grad(loss_fn, has_aux=True)(params, minibatch)
            updates, opt_state = self.optimizer.update(grads, opt_state, params)
            return (optax.apply_updates(params, updates), opt_state), info

        def epoch(carry, key):
            order = shuffled_indices(key, c.num_envs)
            shuffled = jax.tree.map(
                lambda x: x[order].reshape((c.num_minibatches, envs_per_minibatch)
                                           + x.shape[1:]),
                (by_env, start_memory))
            return jax.lax.scan(minibatch_step, carry, shuffled)

        key, epoch_key = jax.random.split(runner.key)
        (params, opt_state), info = jax.lax.scan(
            epoch, (runner.params, runner.opt_state), jax.random.split(epoch_key, c.epochs))
        losses = jax.tree.map(jnp.mean, info)
        return runner._replace(params=params, opt_state=opt_state, key=key), losses
