"""The late part of a training run: from update ``late_start`` on, ``--late-gamma`` and
``--late-step-penalty`` replace the discount and the step penalty, so that once adherence is
learned the last steps of an episode weigh more (pressure on its length).

The switch is data: the update counter the runner carries picks each value inside the
compiled program, so neither the discount nor the penalty recompiles anything."""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp

from normrl.errors import NormrlError
from normrl.train.config import TrainConfig


def with_step_penalty(env_params: Any, step_penalty) -> Any:
    """``env_params`` with its reward's per-step penalty replaced."""
    return env_params.replace(reward=env_params.reward._replace(
        step_penalty=jnp.asarray(step_penalty, jnp.float32)))


def check_env_params(config: TrainConfig, env_params: Any, name: str) -> None:
    """Refuse ``--late-step-penalty`` for an environment whose parameters hold no step penalty."""
    if config.late_step_penalty is None:
        return
    reward = getattr(env_params, "reward", None)
    if not hasattr(reward, "step_penalty") or not hasattr(env_params, "replace"):
        raise NormrlError(f"--late-step-penalty: {name}'s parameters have no reward step "
                          "penalty to change (a normrl environment's have); drop the flag")


def _late(config: TrainConfig, update: jax.Array) -> jax.Array:
    return update >= config.late_start


def gamma_at(config: TrainConfig, update: jax.Array):
    """The discount of update ``update`` (the plain float where no late discount is set)."""
    if config.late_gamma is None:
        return config.gamma
    return jnp.where(_late(config, update), jnp.float32(config.late_gamma),
                     jnp.float32(config.gamma))


def env_params_at(config: TrainConfig, env_params: Any, update: jax.Array) -> Any:
    """The environment parameters of update ``update`` (``env_params`` itself where no late
    step penalty is set)."""
    if config.late_step_penalty is None:
        return env_params
    penalty = jnp.where(_late(config, update), jnp.float32(config.late_step_penalty),
                        env_params.reward.step_penalty)
    return with_step_penalty(env_params, penalty)
