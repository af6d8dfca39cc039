"""The one-step shield: action masks computed from the institution.

For every action the shield simulates the step (the world's step, the labeling and the
monitor: the environment's own ``step``, vmapped over the actions inside ``jit``) and masks
the actions after which some norm would enter v that was not in v before::

    shield = Shield(env)                                   # any normrl Environment, NormEnv
    mask, fallback = shield.mask(key, state, params)       # bool[A], bool
    env = Shielded(env, observe=True)                      # the mask in info and obs

A step never deadlocks: where every action would violate, every action is allowed and
``fallback`` is true (the event is counted, :class:`Shielded` and the trainer report it).

The simulation uses the key it is given. The step of normrl's worlds and of a wrapped
deterministic environment does not depend on its key, so the mask is exact; for an
environment whose step draws from its key the mask is exact only when it is computed with the
key the step will use, as the trainer does (:func:`step_keys`).

Several agents (``num_agents`` > 1, actions ``int[n]``): :meth:`Shield.agent_masks` shields
each agent against the others' current actions (``n × A`` simulated steps);
:meth:`Shield.joint_mask` simulates every joint action (``A ** n`` steps), for small ``n``.
"""

from __future__ import annotations

import itertools
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from normrl.functional.base import Environment
from normrl.errors import NormrlError

VIOLATED = 2  # the monitor's v


class ShieldError(NormrlError):
    """The environment cannot be simulated one step ahead."""


def norm_states(env: Any, state: Any) -> jax.Array | None:
    """Each norm's state (int8[N]) in ``state``, seen through the env's wrappers; None for an
    environment whose state does not keep them."""
    unwrap = getattr(env, "unwrapped_state", None)
    return getattr(unwrap(state) if unwrap is not None else state, "ns", None)


def new_violations(before: jax.Array, after: jax.Array) -> jax.Array:
    """bool[..., N]: the norms that a step took into v (the violations it committed)."""
    return (after == VIOLATED) & (before != VIOLATED)


def step_costs(before: jax.Array, after: jax.Array) -> jax.Array:
    """int32[..., N]: one per violation the step committed, per norm; summed over an episode
    it is the number of violations of each norm in that episode."""
    return new_violations(before, after).astype(jnp.int32)


def step_keys(key: jax.Array, n: int) -> jax.Array:
    """The per-environment step keys :func:`normrl.functional.base.batch_step_autoreset` derives
    from ``key`` (the shield simulates with the keys the step will use)."""
    return jax.random.split(jax.random.split(key)[0], n)


def missing_for_shield(env: Any, params: Any = None) -> str | None:
    """What ``env`` lacks for a shield computed by simulation, or None."""
    if not callable(getattr(env, "step", None)) or not callable(getattr(env, "reset", None)) \
            or not hasattr(env, "num_actions"):
        return "functional reset(key, params), step(key, state, action, params) and num_actions"
    if params is None:
        default = getattr(env, "default_params", None)
        params = default() if callable(default) else default
    _, state = jax.eval_shape(env.reset, jax.random.key(0), params)
    if norm_states(env, state) is None:
        return "a state that keeps each norm's state (state.ns, as a NormEnv's does)"
    return None


def allow_all_if_empty(mask: jax.Array) -> tuple[jax.Array, jax.Array]:
    """``(mask, fallback)``: where no action of the last axis is allowed, all are."""
    fallback = ~jnp.any(mask, axis=-1)
    return mask | fallback[..., None], fallback


class Shield:
    """Masks of the actions that would commit a violation in the next step (module docs)."""

    def __init__(self, env: Any, params: Any = None, name: str | None = None):
        missing = missing_for_shield(env, params)
        if missing is not None:
            raise ShieldError(f"cannot shield {name or type(env).__name__}: a shield simulates each "
                              f"action one step ahead and needs {missing}; for a Gymnasium "
                              "environment give predict(obs, action, info, env) -> atoms")
        self.env = env
        self.num_actions = int(env.num_actions)
        self.num_agents = int(getattr(env, "num_agents", 1))

    def _violations(self, key, state, actions, params) -> jax.Array:
        """bool[K, N]: the violations each of the K candidate actions would commit."""
        before = norm_states(self.env, state)

        def one(action):
            info = self.env.step(key, state, action, params)[5]
            return new_violations(before, info["ns"])

        return jax.vmap(one)(actions)

    def violations(self, key, state, params) -> jax.Array:
        """bool[A, N] (one agent): which norms each action would violate."""
        return self._violations(key, state, jnp.arange(self.num_actions), params)

    def mask(self, key, state, params) -> tuple[jax.Array, jax.Array]:
        """``(allowed bool[A], fallback bool)`` for one agent's environment."""
        if self.num_agents > 1:
            raise ShieldError(f"{type(self.env).__name__} has {self.num_agents} agents; use "
                              "agent_masks (each agent against the others' actions) or "
                              "joint_mask (every joint action)")
        return allow_all_if_empty(~jnp.any(self.violations(key, state, params), axis=-1))

    def agent_masks(self, key, state, actions, params) -> tuple[jax.Array, jax.Array]:
        """``(allowed bool[n, A], fallback bool[n])``: agent i's action a is allowed when the
        joint action ``actions`` with agent i's replaced by a commits no violation."""
        n, a = self.num_agents, self.num_actions
        candidates = jnp.broadcast_to(actions, (n, a, n))
        candidates = jnp.where(jnp.eye(n, dtype=bool)[:, None, :],
                               jnp.arange(a)[None, :, None], candidates)
        bad = self._violations(key, state, candidates.reshape(n * a, n), params)
        return allow_all_if_empty(~jnp.any(bad, axis=-1).reshape(n, a))

    def joint_mask(self, key, state, params) -> tuple[jax.Array, jax.Array]:
        """``(allowed bool[A, ..., A] (n axes), fallback bool)``: every joint action."""
        n, a = self.num_agents, self.num_actions
        joint = jnp.asarray(list(itertools.product(range(a), repeat=n)), jnp.int32)
        bad = self._violations(key, state, joint, params)
        allowed, fallback = allow_all_if_empty(~jnp.any(bad, axis=-1))
        return allowed.reshape((a,) * n), fallback


class ShieldedState(NamedTuple):
    inner: Any  # the wrapped environment's state
    action_mask: jax.Array  # bool[A]: the actions allowed in this state
    fallbacks: jax.Array  # int32: steps of this episode where every action would violate


class Shielded(Environment):
    """A one-agent environment whose ``info["action_mask"]`` (and, with ``observe``, the end of
    the observation, as 0/1) holds the actions the shield allows in the state the step reached
    (after an auto-reset, read the observation or ``state.action_mask``: the new episode's).
    ``info["shield_fallback"]`` says the mask allows all because every action would violate;
    ``state.fallbacks`` counts those steps in the episode. Everything else is the env's."""

    def __init__(self, env: Any, observe: bool = False):
        self.env, self.observe, self.shield = env, observe, Shield(env)
        if self.shield.num_agents > 1:
            raise ShieldError(f"Shielded is for one agent; {type(env).__name__} has "
                              f"{self.shield.num_agents}: call Shield.agent_masks or joint_mask")

    def _obs(self, obs, mask):
        return jnp.concatenate([obs, mask.astype(obs.dtype)], -1) if self.observe else obs

    # the wrapped env gets the keys it would get unwrapped (the same episodes); the mask
    # simulates with a key of its own
    def reset(self, key, params):
        mask_key = jax.random.fold_in(key, 1)
        obs, inner = self.env.reset(key, params)
        mask, fallback = self.shield.mask(mask_key, inner, params)
        return self._obs(obs, mask), ShieldedState(inner, mask, fallback.astype(jnp.int32))

    def step(self, key, state: ShieldedState, action, params):
        mask_key = jax.random.fold_in(key, 1)
        obs, inner, reward, terminated, truncated, info = self.env.step(key, state.inner, action,
                                                                        params)
        mask, fallback = self.shield.mask(mask_key, inner, params)
        info = dict(info, action_mask=mask, shield_fallback=fallback)
        state = ShieldedState(inner, mask, state.fallbacks + fallback.astype(jnp.int32))
        return self._obs(obs, mask), state, reward, terminated, truncated, info

    def default_params(self):
        return self.env.default_params()

    @property
    def num_actions(self) -> int:
        return self.shield.num_actions

    @property
    def action_names(self) -> tuple[str, ...]:
        return self.env.action_names

    @property
    def unwrapped(self):
        return getattr(self.env, "unwrapped", self.env)

    @property
    def observation_size(self) -> int:
        extra = self.shield.num_actions if self.observe else 0
        return self.env.observation_size + extra

    def unwrapped_state(self, state: ShieldedState):
        unwrap = getattr(self.env, "unwrapped_state", None)
        return unwrap(state.inner) if unwrap is not None else state.inner

    def __getattr__(self, name: str) -> Any:
        if name in ("env", "observe", "shield"):
            raise AttributeError(name)
        return getattr(self.env, name)
