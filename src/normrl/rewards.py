"""Norm rewards ``F_norm`` (docs/semantics.md §5) as pure functions of an array namespace ``xp``
(:mod:`normrl.semantics.xp`): JAX by default, inside the environments' jitted steps, or NumPy
(``xp=numpy_namespace()``, ``RewardParams.for_family(..., backend="numpy")``) in the wrappers.

Every family maps the norm states before and after a step, plus a small carry, to a
reward per agent and whether the episode should end:

    params = RewardParams.for_family("restart_after_violation", num_norms=5)
    carry = reward_init(prev_ns)                                 # at reset
    carry, reward, done = norm_reward(params, carry, prev_ns, ns, norm_agents, role_agents)

* ``adherence``: +1 at the step the prefix first adheres (every norm f); ends there.
* ``transitions``: a 3×3 table ``[from, to]`` per norm (default (n,f) = +1/N,
  (n,v) = (f,v) = -1/N) plus the adherence reward; ends at adherence.
* ``stop_after_violation``: (n,f) = +1/N until any norm is v, then 0 for the rest of the
  episode (the step of the violation included); plus the adherence reward.
* ``restart_after_violation``: as ``stop_after_violation`` and also ends at the first violation.

Every agent also gets ``-step_penalty`` each step, and, with a potential weight ``c > 0``, the
potential-based shaping of Ng, Harada & Russell (1999), which leaves the ranking of policies
under the family's reward unchanged:

    F(s, s') = discount * Phi(s') - Phi(s),   Phi(s) = c * (norms in f) / N,

where ``discount`` is the learner's discount and ``Phi`` of a terminal state is 0: the step's
reward holds ``discount * Phi(s') - Phi(s)``, and whoever ends the episode by termination (not
by a time limit, which bootstraps) takes back ``discount * Phi(s')`` with :func:`at_termination`.
``c = 0`` (the default) gives the rewards without it, bit for bit.

Multi-agent: the adherence reward goes to every agent grounded to some role; a norm's shaping
reward, and its share of ``Phi``, go to the agents grounded to the roles of that norm's triples
(``Monitor.norm_agents``). The norm states may carry a leading batch axis (``ns[E, N]``),
which the NumPy wrappers use to step many environments.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from normrl._names import REWARD_FAMILIES
from normrl.semantics.reference import FULFILLED, NEUTRAL, VIOLATED
from normrl.semantics.xp import ArrayNamespace, jax_namespace, namespace

FAMILIES = REWARD_FAMILIES
STEP_PENALTY = 1e-4


class RewardParams(NamedTuple):
    """Data (not code): a batch of environments may mix families without recompiling."""

    family: Any  # int32 index into FAMILIES
    table: Any  # float32[N, 3, 3]: reward of each (from, to) transition per norm
    adherence_reward: Any  # float32
    step_penalty: Any  # float32
    potential: Any = 0.0  # float32 c: the weight of the potential Phi = c * (norms in f) / N
    discount: Any = 1.0  # float32: the discount of the potential-based shaping (the learner's)

    @classmethod
    def for_family(cls, family: str, num_norms: int, *, table=None,
                   adherence_reward: float = 1.0, step_penalty: float = STEP_PENALTY,
                   potential: float = 0.0, discount: float = 1.0,
                   backend: str = "jax") -> RewardParams:
        """The parameters as arrays of ``backend`` ("jax" or "numpy")."""
        if family not in FAMILIES:
            raise ValueError(f"unknown reward family '{family}'; expected one of "
                             f"{', '.join(FAMILIES)}")
        if table is None:
            table = default_table(num_norms, family)
        table = np.broadcast_to(np.asarray(table, dtype=np.float32), (num_norms, 3, 3))
        xp = namespace(backend)
        return cls(xp.asarray(FAMILIES.index(family), dtype=xp.int32), xp.asarray(table),
                   xp.asarray(adherence_reward, dtype=xp.float32),
                   xp.asarray(step_penalty, dtype=xp.float32),
                   xp.asarray(potential, dtype=xp.float32), xp.asarray(discount, dtype=xp.float32))


def default_table(num_norms: int, family: str = "transitions") -> np.ndarray:
    """float32[3, 3] indexed [from, to]; the shaping families only use (n, f)."""
    table = np.zeros((3, 3), dtype=np.float32)
    if family == "adherence" or num_norms == 0:
        return table
    table[NEUTRAL, FULFILLED] = 1.0 / num_norms
    if family == "transitions":
        table[NEUTRAL, VIOLATED] = table[FULFILLED, VIOLATED] = -1.0 / num_norms
    return table


class RewardCarry(NamedTuple):
    violated: Any  # bool: some norm has been v in this episode
    adhered: Any  # bool: the prefix has adhered at some step


def reward_init(ns: Any, xp: ArrayNamespace | None = None) -> RewardCarry:
    """The carry at reset, from the norm states of the empty prefix."""
    xp = xp or jax_namespace()
    return RewardCarry(xp.any(ns == VIOLATED, axis=-1),
                       xp.all(ns == FULFILLED, axis=-1) & (ns.shape[-1] > 0))


def norm_reward(params: RewardParams, carry: RewardCarry, prev_ns: Any, ns: Any,
                norm_agents: Any, role_agents: Any, xp: ArrayNamespace | None = None):
    """One step: ``(carry, reward float32[A], done bool)``.

    ``norm_agents`` bool[N, A]: which agents each norm's shaping reward goes to;
    ``role_agents`` bool[A]: the agents grounded to some role (they get the adherence reward).
    """
    xp = xp or jax_namespace()
    family = params.family
    adheres = xp.all(ns == FULFILLED, axis=-1)
    first_adherence = adheres & ~carry.adhered
    violated_now = xp.any(ns == VIOLATED, axis=-1)
    violated = carry.violated | violated_now

    # the table entry of each norm's (from, to), picked by one select per entry: elementwise,
    # so it fuses into the step, where a gather per environment or a masked sum over a
    # [..., N, 3, 3] array (materialized, then reduced) would not
    per_norm = 0.0
    states = range(params.table.shape[-1])
    for before in states:
        for after in states:
            per_norm = xp.where((prev_ns == before) & (ns == after),
                                params.table[..., before, after], per_norm)
    is_adherence = family == FAMILIES.index("adherence")
    stops = family >= FAMILIES.index("stop_after_violation")
    per_norm = xp.where(is_adherence | (stops & violated[..., None]), 0.0, per_norm)

    shaping = xp.sum(per_norm[..., :, None] * norm_agents, axis=-2)
    bonus = xp.where(first_adherence, params.adherence_reward, 0.0)[..., None] * role_agents
    shaped = shaping + bonus - params.step_penalty
    reward = (shaped + params.discount * potential(params, ns, norm_agents, xp)
              - potential(params, prev_ns, norm_agents, xp)).astype(xp.float32)
    restarts = family == FAMILIES.index("restart_after_violation")
    done = adheres | (restarts & violated_now)
    return RewardCarry(violated, carry.adhered | adheres), reward, done


def potential(params: RewardParams, ns: Any, norm_agents: Any,
              xp: ArrayNamespace | None = None):
    """``Phi`` per agent, float32[..., A]: ``c`` times the share of the norms in f, counting
    for each agent the norms whose shaping reward goes to it (``norm_agents`` bool[N, A])."""
    xp = xp or jax_namespace()
    fulfilled = ((ns == FULFILLED)[..., :, None] & norm_agents).astype(xp.float32)
    count = xp.sum(fulfilled, axis=-2)
    return params.potential * count / max(ns.shape[-1], 1)


def at_termination(params: RewardParams, reward: Any, ns: Any, norm_agents: Any, terminated: Any,
                   xp: ArrayNamespace | None = None):
    """A step's reward (float32[..., A]) with ``Phi`` of the state it reached, ``ns``, set to 0
    where the episode terminated (``terminated`` bool[...]); a time-limit truncation is not a
    termination."""
    xp = xp or jax_namespace()
    taken_back = params.discount * potential(params, ns, norm_agents, xp)
    ended = xp.asarray(terminated)[..., None]
    return (reward - xp.where(ended, taken_back, 0.0)).astype(xp.float32)
