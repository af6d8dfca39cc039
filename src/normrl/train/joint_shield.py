"""The one-step shield for several agents that act at once (:class:`~normrl.train.ippo.IPPO`):
every joint action simulated, then the actions sampled agent by agent.

Each step the shield simulates every joint action of every environment
(:meth:`~normrl.functional.shield.Shield.joint_mask`, ``A ** n`` simulated steps). Agent 0
may take an action that some choice of the others' actions keeps free of violations; agent i
an action that, with the actions agents 0..i-1 have already drawn, some choice of the rest
keeps free. So the joint action taken commits no violation a one-step shield can see, and no
agent is ever left without an action. Where every joint action would violate, all are
allowed and the step counts as a fallback.

Shielding each agent against the others' current actions instead
(:meth:`~normrl.functional.shield.Shield.agent_masks`, ``n × A`` steps) is cheaper but not
safe when agents draw at once: under ``equals((Buyer, Pay), (Seller, ReceivePayment))``
the buyer's Pay is masked while the seller is about to do something else, the seller's
ReceivePayment is the only action allowed while the buyer is about to Pay, and after both
redraw, the seller receives a payment the buyer no longer makes.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from normrl.functional.shield import Shield, ShieldError
from normrl.train.masking import masked_logits

MAX_JOINT_ACTIONS = 4096
"""The most joint actions (``A ** n``) the shield simulates per environment and step."""


def joint_shield(env, env_params, name: str) -> Shield:
    """The shield of a multi-agent environment whose joint actions are few enough to simulate."""
    shield = Shield(env, env_params, name=name)
    joint = shield.num_actions ** shield.num_agents
    if joint > MAX_JOINT_ACTIONS:
        raise ShieldError(f"cannot shield {name}: its {shield.num_agents} agents have "
                          f"{shield.num_actions} actions each, {joint} joint actions to "
                          f"simulate every step (at most {MAX_JOINT_ACTIONS})")
    return shield


def joint_masks(shield: Shield, keys: jax.Array, states, env_params):
    """``(allowed bool[E, A, ..., A], fallback bool[E])`` of every environment's state,
    simulated with the keys its step will use (``keys[e]``; for a step of
    :func:`~normrl.functional.base.batch_step_autoreset`, :func:`step_keys` of its key)."""
    return jax.vmap(shield.joint_mask, (0, 0, None))(keys, states, env_params)


def choose_joint(logits: jax.Array, allowed: jax.Array, key: jax.Array, greedy: bool = False):
    """``(action int32[n, E], mask bool[n, E, A])``: each agent's action drawn from (or, greedy,
    the argmax of) its logits ``[n, E, A]`` masked by what ``allowed`` ``[E, A, ..., A]`` leaves
    it after the earlier agents' actions; ``mask`` is each agent's mask, for the loss."""
    agents, envs = logits.shape[0], logits.shape[1]
    rows = jnp.arange(envs)
    remaining = allowed  # [E, A, ..., A]: the joint actions still open to the agents left
    actions, masks = [], []
    for agent, agent_key in enumerate(jax.random.split(key, agents)):
        mask = jnp.any(remaining.reshape(envs, remaining.shape[1], -1), axis=-1)  # [E, A]
        chosen = masked_logits(logits[agent], mask)
        action = (jnp.argmax(chosen, -1) if greedy
                  else jax.random.categorical(agent_key, chosen)).astype(jnp.int32)
        remaining = remaining[rows, action]
        actions.append(action)
        masks.append(mask)
    return jnp.stack(actions), jnp.stack(masks)
