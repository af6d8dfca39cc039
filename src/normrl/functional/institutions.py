"""Several institutions on one trajectory: the main one (the task) and extra ones (for example
Courtesy beside the Market), each with its own grounding, monitor and norm states, all reading
the same frame.

    env = normrl.wrap(world, institution, domain, grounding, labeling=...,
                      extras=[(courtesy, courtesy_grounding)])
    info["ns"]                                    # the main institution's norm states
    info["institutions"]["Courtesy"]["ns"]        # the extra one's, same step, same frame

The reward is one :func:`normrl.rewards.norm_reward` over the norms of all institutions side by
side, so it follows the reward rules with "the norms" read as the union:

* each norm's shaping reward goes to the agents of *its* institution's roles in that norm,
  and each institution's table is scaled by its own norm count (1/N_i), so adding an
  institution leaves the main one's terms exactly as they were;
* the adherence reward is paid once, at the first step where every norm of every institution
  is f, to every agent grounded to a role of any institution; the episode ends there (or at
  the first violation of any norm under ``restart_after_violation``);
* ``stop_after_violation`` stops all shaping at the first violation of any institution.

With no extra institution every function here reduces to the single-institution one.
"""

from __future__ import annotations

from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np

from normrl.functional.base import Info, norm_info
from normrl.grounding import GroundingMasks
from normrl.institution.model import Institution
from normrl.rewards import RewardParams, default_table
from normrl.monitor import Monitor


def check_names(institutions: Sequence[Institution]) -> None:
    """Institutions are told apart by name (the keys of ``info["institutions"]``)."""
    names = [i.name for i in institutions]
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise ValueError(f"institution '{repeated[0]}' is given twice; each institution on a "
                         "trajectory needs its own name")


def joint_reward_params(family: str, monitors: Sequence[Monitor]) -> RewardParams:
    """One :class:`RewardParams` over all institutions' norms, each block of the table scaled
    by its own institution's norm count (the main block is the single-institution table)."""
    if len(monitors) == 1:
        return RewardParams.for_family(family, monitors[0].num_norms)
    blocks = [np.broadcast_to(default_table(m.num_norms, family), (m.num_norms, 3, 3))
              for m in monitors]
    total = sum(m.num_norms for m in monitors)
    table = np.concatenate(blocks) if total else np.zeros((0, 3, 3), np.float32)
    return RewardParams.for_family(family, total, table=table)


def joined(parts: Sequence[jax.Array]) -> jax.Array:
    """The parts side by side on their last axis (one part: itself)."""
    return parts[0] if len(parts) == 1 else jnp.concatenate(parts, axis=-1)


def norm_agents(monitors: Sequence[Monitor], masks: Sequence[GroundingMasks]) -> jax.Array:
    """bool[N_total, A]: per norm of every institution, the agents of its roles."""
    rows = [m.norm_agents(g) for m, g in zip(monitors, masks)]
    return rows[0] if len(rows) == 1 else jnp.concatenate(rows)


def role_agents(masks: Sequence[GroundingMasks]) -> jax.Array:
    """bool[A]: agents grounded to some role of some institution (they get the adherence
    reward)."""
    per = [jnp.any(jnp.asarray(g.role), axis=0) for g in masks]
    return per[0] if len(per) == 1 else jnp.any(jnp.stack(per), axis=0)


def institutions_info(institutions: Sequence[Institution], ns: Sequence[jax.Array],
                      final: Sequence[jax.Array]) -> dict[str, Info]:
    """``{name: {"ns", "cost", "adheres", "final"}}`` per institution (the main one too)."""
    return {i.name: norm_info(n, f) for i, n, f in zip(institutions, ns, final)}


def fixed_masks(masks: GroundingMasks) -> GroundingMasks:
    """A grounding's masks as JAX arrays (extra institutions have one grounding each)."""
    return GroundingMasks(*(jnp.asarray(m) for m in masks))
