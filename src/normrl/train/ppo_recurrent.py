"""PPO with a recurrent (GRU) policy: ``--recurrent UNITS``.

The rollout carries each environment's GRU state and zeroes it when an episode ends. The
update replays each environment's rollout from the state it started with, so minibatches
are whole environments (``minibatch_size / num_steps`` of them), not shuffled steps, and
the gradient flows back through the rollout's ``num_steps`` steps (truncated BPTT). The
rest (GAE, the clipped objective, metrics, checkpoints) is :class:`normrl.train.ppo.PPO`'s.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from normrl.train import late
from normrl.train.networks import (
    init_recurrent_actor_critic,
    policy_step,
    recurrent_sequence,
)
from normrl.train.ppo import (
    PPO,
    Runner,
    Transition,
    gae,
    ppo_loss,
    update_metrics,
)


class RecurrentPPO(PPO):
    def init(self, key: jax.Array) -> Runner:
        c = self.config
        return self._new_runner(
            key, lambda k: init_recurrent_actor_critic(
                k, self.env.observation_size, self.env.num_actions, c.hidden, c.recurrent),
            memory=jnp.zeros((c.num_envs, c.recurrent), jnp.float32),
            first=jnp.ones(c.num_envs, bool))

    def update(self, runner: Runner, _=None):
        c = self.config

        def one_step(carry, _):
            runner, stats = carry
            key, action_key, step_key = jax.random.split(runner.key, 3)
            logits, value, memory = policy_step(runner.params, runner.obs, runner.memory,
                                                c.precision)
            action = jax.random.categorical(action_key, logits)
            log_prob = jnp.take_along_axis(jax.nn.log_softmax(logits), action[:, None], 1)[:, 0]
            after, stats, reward, done = self._env_step(runner, stats, step_key, action)
            transition = Transition(runner.obs, action, log_prob, value, reward, done,
                                    runner.first)
            # the next episode of an env that ended starts from an empty memory
            memory = jnp.where(done[:, None], 0.0, memory)
            return (after._replace(key=key, memory=memory, first=done), stats), transition

        start_memory = runner.memory
        (runner, stats), batch = jax.lax.scan(one_step, (runner, self._zero_stats()), None,
                                              c.num_steps)
        _, last_value, _ = policy_step(runner.params, runner.obs, runner.memory, c.precision)
        advantages, targets = gae(batch, last_value, late.gamma_at(c, runner.update),
                                  c.gae_lambda)
        runner, losses = self._learn_sequences(runner, batch, advantages, targets, start_memory)
        return runner._replace(update=runner.update + 1), update_metrics(stats, losses)

    def _learn_sequences(self, runner: Runner, batch: Transition, advantages, targets,
                         start_memory):
        c = self.config
        entropy_coef = self._entropy_coef(runner)
        # environments first: [E, T, ...], so that a minibatch is a block of environments
        by_env = jax.tree.map(lambda x: jnp.swapaxes(x, 0, 1), (batch, advantages, targets))

        def loss_fn(params, minibatch):
            (tr, adv, target), memory = minibatch
            tr, adv, target = jax.tree.map(lambda x: jnp.swapaxes(x, 0, 1), (tr, adv, target))
            logits, value = recurrent_sequence(params, tr.obs, tr.first, memory, c.precision)
            return ppo_loss(c, entropy_coef, logits, value, tr, adv, target)

        return self._run_epochs(runner, (by_env, start_memory), loss_fn)
