"""The functional environment protocol (gymnax style) that every normrl environment follows.

    env, params = normrl.envs.make("Store-v0")
    obs, state = env.reset(key, params)
    obs, state, reward, terminated, truncated, info = env.step(key, state, action, params)

``state`` and ``params`` are JAX pytrees, so ``reset`` and ``step`` jit and vmap over keys,
states and params alike. A gymnax 5-tuple step ``(obs, state, reward, done, info)`` is read as
the 6-tuple with ``done`` as terminated (:func:`split_step`). An environment with an
institution (``normrl.make``'s, or any inside :func:`normrl.wrap`) has in ``info``

* ``ns`` int8[N]: each norm's state after the step (0 n, 1 f, 2 v),
* ``cost`` int32: the number of norms in v (for constrained RL),
* ``adheres`` bool: every norm is f,
* ``final`` bool[N]: the verdict can no longer change.

:meth:`Environment.step` does not reset; :meth:`Environment.step_autoreset` (training) starts a
fresh episode in the same call when one ends, returning the new episode's first observation and
the ended episode's last one in ``info["final_obs"]``.

The grounding of an episode is data: the norm wrapper's ``params.groundings`` holds G
candidate groundings
(stacked :class:`~normrl.grounding.GroundingMasks`) and ``params.grounding_logits`` their
log-weights; ``reset`` draws one per episode. Changing the candidates or their weights (same G)
never recompiles; a fixed grounding is G = 1.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import cached_property, partial
from typing import Any, Generic, TypeVar

import jax
import jax.numpy as jnp
import numpy as np

from normrl.errors import NormrlError
from normrl.grounding import Grounding, GroundingMasks
from normrl.semantics.reference import FULFILLED, VIOLATED

State = TypeVar("State")
Params = TypeVar("Params")
Obs = jax.Array
Info = dict[str, Any]


def stack_groundings(masks: Sequence[GroundingMasks]) -> GroundingMasks:
    """G candidate groundings as one stacked GroundingMasks (leading axis G)."""
    if not masks:
        raise ValueError("need at least one grounding")
    return GroundingMasks(*(jnp.asarray(np.stack([np.asarray(getattr(m, f)) for m in masks]))
                            for f in GroundingMasks._fields))


def grounding_candidates(env: Environment, groundings, weights=None):
    """``(stacked masks, log-weights)`` of the candidate groundings an episode is drawn from;
    ``groundings`` is one Grounding, several, or None for the env's default."""
    if groundings is None:
        groundings = env.default_grounding()
    if isinstance(groundings, Grounding):
        groundings = [groundings]
    masks = stack_groundings([g.masks(env.institution, env.domain) for g in groundings])
    w = np.ones(len(groundings)) if weights is None else np.asarray(weights, dtype=float)
    return masks, jnp.asarray(np.log(w / w.sum()), jnp.float32)


def split_part(key: jax.Array, index: int, num: int = 2) -> jax.Array:
    """``jax.random.split(key, num)[index]``, computed alone where it is ``fold_in(key,
    index)`` (threefry with partitionable splits, JAX's default): a split hashes all ``num``
    counters in one loop, from which XLA cannot drop the keys nobody reads."""
    if jax.config.jax_threefry_partitionable and str(jax.random.key_impl(key)) == "threefry2x32":
        return jax.random.fold_in(key, index)
    return jax.random.split(key, num)[index]


def sample_grounding(key: jax.Array, groundings: GroundingMasks,
                     logits: jax.Array) -> GroundingMasks:
    """One grounding from the stacked candidates, drawn with ``softmax(logits)`` (G is a
    shape, so a fixed grounding, G = 1, skips the draw without a second program)."""
    if logits.shape[0] == 1:
        return GroundingMasks(*(m[0] for m in groundings))
    index = jax.random.categorical(key, logits)
    return GroundingMasks(*(jnp.take(m, index, axis=0) for m in groundings))


class ProtocolError(NormrlError):
    """An environment does not follow the functional reset/step protocol."""


def split_step(out: Any, kind: str = "environment"):
    """A 5- or 6-tuple step as ``(obs, state, reward, terminated, truncated, info)``:
    gymnax's ``done`` counts as terminated. Anything else is one ProtocolError naming it."""
    if not isinstance(out, tuple) or len(out) not in (5, 6):
        got = f"a {len(out)}-tuple" if isinstance(out, tuple) else type(out).__name__
        raise ProtocolError(f"{kind}.step returned {got}; expected (obs, state, reward, done, "
                            "info) or (obs, state, reward, terminated, truncated, info)")
    if len(out) == 5:
        obs, state, reward, done, info = out
        return obs, state, reward, jnp.asarray(done, bool), jnp.bool_(False), dict(info)
    obs, state, reward, terminated, truncated, info = out
    return (obs, state, reward, jnp.asarray(terminated, bool), jnp.asarray(truncated, bool),
            dict(info))


def norm_info(ns: jax.Array, final: jax.Array) -> Info:
    return {"ns": ns, "cost": jnp.sum(ns == VIOLATED).astype(jnp.int32),
            "adheres": jnp.all(ns == FULFILLED), "final": final}


class Environment(Generic[State, Params]):
    """Base class: subclasses implement ``reset`` and ``step``; the rest is shared."""

    name: str = "Environment"

    def default_params(self) -> Params:
        raise NotImplementedError

    def reset(self, key: jax.Array, params: Params) -> tuple[Obs, State]:
        raise NotImplementedError

    def step(self, key: jax.Array, state: State, action: jax.Array,
             params: Params) -> tuple[Obs, State, jax.Array, jax.Array, jax.Array, Info]:
        raise NotImplementedError

    @property
    def observation_size(self) -> int:
        raise NotImplementedError

    @property
    def num_actions(self) -> int:
        raise NotImplementedError

    @property
    def action_names(self) -> tuple[str, ...]:
        raise NotImplementedError

    @property
    def unwrapped(self) -> Environment:
        """The innermost environment (a wrapper's planner and viewer are its)."""
        return self

    def unwrapped_state(self, state):
        """``state`` as :attr:`unwrapped` knows it (a wrapper strips what it added)."""
        return state

    @cached_property
    def jit_reset(self):
        """``jax.jit(self.reset)``, compiled once per environment object."""
        return jax.jit(self.reset)

    @cached_property
    def jit_step(self):
        """``jax.jit(self.step)``, compiled once per environment object."""
        return jax.jit(self.step)

    @cached_property
    def jit_batch_reset(self):
        """``reset`` vmapped over a batch of keys (shared params), jitted once."""
        return jax.jit(jax.vmap(self.reset, (0, None)))

    @cached_property
    def jit_batch_step(self):
        """:func:`batch_step_autoreset` on this environment, jitted once per ``reset_ratio``."""
        return jax.jit(partial(batch_step_autoreset, self), static_argnames="reset_ratio")

    def step_autoreset(self, key: jax.Array, state: State, action: jax.Array, params: Params):
        """``step``, then a fresh episode where this one ended (select, no Python branch)."""
        step_key, reset_key = jax.random.split(key)
        obs, state, reward, terminated, truncated, info = self.step(step_key, state, action, params)
        new_obs, new_state = self.reset(reset_key, params)
        done = terminated | truncated
        state = jax.tree_util.tree_map(lambda new, old: jnp.where(done, new, old), new_state, state)
        info = dict(info, final_obs=obs)
        obs = jnp.where(done, new_obs, obs)
        return obs, state, reward, terminated, truncated, info


class Wrapper(Environment):
    """An environment around ``self.env`` whose state keeps the inner one as ``state.inner``;
    what a wrapper does not change (its params, sizes, actions, the world below) is the inner
    environment's."""

    def __init__(self, env: Environment):
        self.env = env
        self.name = getattr(env, "name", type(env).__name__)

    def default_params(self):
        return self.env.default_params()

    @property
    def observation_size(self) -> int:
        return self.env.observation_size

    @property
    def num_actions(self) -> int:
        return self.env.num_actions

    @property
    def action_names(self) -> tuple[str, ...]:
        return self.env.action_names

    @property
    def unwrapped(self) -> Environment:
        return self.env.unwrapped

    def unwrapped_state(self, state):
        return self.env.unwrapped_state(state.inner)


def batch_step_autoreset(env: Environment, key: jax.Array, states, actions: jax.Array,
                         params, reset_ratio: int = 1):
    """``vmap(step)`` over a batch (leading axis n, shared params), then fresh episodes for
    the ones that ended, as :meth:`Environment.step_autoreset` does, but cheaper (any
    functional environment: a gymnax 5-tuple step comes back as the 6-tuple):

    * no reset is computed at all in a step where no episode ended (``lax.cond``);
    * with ``reset_ratio`` r > 1 only ``ceil(n / r)`` fresh episodes are drawn per step and
      shared out among the ended ones ("optimistic resets"): when more than n / r episodes
      end in the same step, some start from the same initial state. r = 1 is exact.

    A reset costs several steps (it draws the item placement, the start and the grounding),
    so with many short episodes r = 8 or 16 speeds training up a lot.
    """
    n = actions.shape[0]
    step_key, reset_key = jax.random.split(key)
    obs, states, reward, terminated, truncated, info = split_step(jax.vmap(
        env.step, (0, 0, 0, None))(jax.random.split(step_key, n), states, actions, params),
        type(env).__name__)
    done = terminated | truncated
    slots = -(-n // max(1, reset_ratio))

    def fresh(args):
        obs, states = args
        new_obs, new_states = jax.vmap(env.reset, (0, None))(jax.random.split(reset_key, slots),
                                                               params)
        slot = (jnp.cumsum(done) - 1) % slots
        pick = lambda new, old: jnp.where(
            done.reshape((n,) + (1,) * (old.ndim - 1)), new[slot], old)
        return pick(new_obs, obs), jax.tree_util.tree_map(pick, new_states, states)

    info = dict(info, final_obs=obs)
    obs, states = jax.lax.cond(jnp.any(done), fresh, lambda args: args, (obs, states))
    return obs, states, reward, terminated, truncated, info
