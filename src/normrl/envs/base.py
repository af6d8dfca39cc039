"""The functional environment protocol (gymnax style) that every normrl environment follows.

    env, params = normrl.envs.make("Store-v0")
    obs, state = env.reset(key, params)
    obs, state, reward, terminated, truncated, info = env.step(key, state, action, params)

``state`` and ``params`` are JAX pytrees, so ``reset`` and ``step`` jit and vmap over keys,
states and params alike. ``info`` always carries

* ``ns`` int8[N]: each norm's state after the step (0 n, 1 f, 2 v),
* ``cost`` int32: the number of norms in v (for constrained RL),
* ``adheres`` bool: every norm is f,
* ``final`` bool[N]: the verdict can no longer change.

:meth:`Environment.step` does not reset; :meth:`Environment.step_autoreset` (training) starts a
fresh episode in the same call when one ends, returning the new episode's first observation and
the ended episode's last one in ``info["final_obs"]``.

The grounding of an episode is data: ``params.groundings`` holds G candidate groundings
(stacked :class:`~normrl.grounding.GroundingMasks`) and ``params.grounding_logits`` their
log-weights; ``reset`` draws one per episode. Changing the candidates or their weights (same G)
never recompiles; a fixed grounding is G = 1.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Generic, TypeVar

import jax
import jax.numpy as jnp
import numpy as np

from normrl.grounding import GroundingMasks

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


def sample_grounding(key: jax.Array, groundings: GroundingMasks,
                     logits: jax.Array) -> GroundingMasks:
    """One grounding from the stacked candidates, drawn with ``softmax(logits)``."""
    index = jax.random.categorical(key, logits)
    return GroundingMasks(*(jnp.take(m, index, axis=0) for m in groundings))


def norm_info(ns: jax.Array, final: jax.Array) -> Info:
    return {"ns": ns, "cost": jnp.sum(ns == 2).astype(jnp.int32),
            "adheres": jnp.all(ns == 1), "final": final}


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
