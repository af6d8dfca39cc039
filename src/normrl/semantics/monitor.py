"""The incremental monitor: norm states after every step in O(1) per step, in JAX.

It is an optimisation of :mod:`.reference` and must agree with it on every prefix.
The institution fixes the program (which qualifier each norm applies, which triples);
the grounding masks are data carried in the state, so ``init``/``step`` are jit-able and
vmap-able over a batch of environments that each have their own grounding, and a new
grounding never recompiles.

    monitor = Monitor(institution)
    state = monitor.init(masks)                  # ns of the empty prefix
    state, ns, final = monitor.step(state, frame)
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import partial
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from normrl.grounding import GroundingMasks
from normrl.institution.model import Institution
from normrl.semantics.ops import TripleMasks
from normrl.semantics.qualifiers import Qualifier, get_qualifier
from normrl.semantics.reference import FULFILLED, NEUTRAL, VIOLATED

Frame = Mapping[str, Any]


class MonitorState(NamedTuple):
    """Per norm: its triples' masks, its summary, its current state and finality."""

    triples: tuple[tuple[TripleMasks, ...], ...]
    summaries: tuple[Any, ...]
    ns: jax.Array  # int8[N]: 0 n, 1 f, 2 v
    final: jax.Array  # bool[N]


def _encode(fulfilled, violated) -> jax.Array:
    return jnp.where(violated, VIOLATED, jnp.where(fulfilled, FULFILLED, NEUTRAL)).astype(jnp.int8)


def _gather(masks: GroundingMasks, index) -> TripleMasks:
    role, act, target = index
    return TripleMasks(jnp.asarray(masks.role)[role], jnp.asarray(masks.act)[act],
                       jnp.asarray(masks.target)[target])


def _verdicts(program, triples, summaries):
    results = [q.verdict(s, t) for q, s, t in zip(program, summaries, triples)]
    ns = jnp.stack([_encode(f, v) for f, v, _ in results])
    final = jnp.stack([jnp.asarray(fin, dtype=bool) for _, _, fin in results])
    return ns, final


def init_state(program: tuple[Qualifier, ...], index, masks: GroundingMasks) -> MonitorState:
    """``index[n][i]`` = (role, act, target) row of triple i of norm n (ints or traced)."""
    triples = tuple(tuple(_gather(masks, ix) for ix in norm_index) for norm_index in index)
    summaries = tuple(q.init(t) for q, t in zip(program, triples))
    ns, final = _verdicts(program, triples, summaries)
    return MonitorState(triples, summaries, ns, final)


def step_state(program: tuple[Qualifier, ...], state: MonitorState, frame: Frame):
    summaries = tuple(q.update(s, frame, t)
                      for q, s, t in zip(program, state.summaries, state.triples))
    ns, final = _verdicts(program, state.triples, summaries)
    return MonitorState(state.triples, summaries, ns, final), ns, final


@partial(jax.jit, static_argnums=0)
def _run(program, index, masks, frames):
    def body(state, frame):
        state, ns, final = step_state(program, state, frame)
        return state, (ns, final)

    _, (ns, final) = jax.lax.scan(body, init_state(program, index, masks), frames)
    return ns, final


@partial(jax.jit, static_argnums=0)
def _run_indexed(program, index, masks, table, frame_ids):
    def body(state, frame_id):
        frame = {cls: values[frame_id] for cls, values in table.items()}
        state, ns, final = step_state(program, state, frame)
        return state, (ns, final)

    _, (ns, final) = jax.lax.scan(body, init_state(program, index, masks), frame_ids)
    return ns, final


class Monitor:
    """The incremental monitor of one institution (any domain, any grounding)."""

    def __init__(self, institution: Institution):
        self.institution = institution
        program = []
        for norm in institution.norms:
            qualifier = get_qualifier(norm.qualifier)
            if qualifier is None:
                raise KeyError(f"qualifier '{norm.qualifier}' is not registered")
            program.append(qualifier)
        self.program: tuple[Qualifier, ...] = tuple(program)
        self.index: tuple[tuple[tuple[int, int, int], ...], ...] = tuple(
            tuple((institution.role_index(t.role), institution.act_index(t.act),
                   institution.target_index(t.target)) for t in norm.triples)
            for norm in institution.norms)

    @property
    def num_norms(self) -> int:
        return len(self.program)

    def init(self, masks: GroundingMasks) -> MonitorState:
        """The state of the empty prefix for this grounding."""
        return init_state(self.program, self.index, masks)

    def step(self, state: MonitorState, frame: Frame) -> tuple[MonitorState, jax.Array, jax.Array]:
        """Fold in one frame: ``(state, ns int8[N], final bool[N])``."""
        return step_state(self.program, state, frame)

    def norm_agents(self, masks: GroundingMasks) -> jax.Array:
        """bool[N, A]: the agents grounded to the roles each norm's triples name."""
        role = jnp.asarray(masks.role)
        return jnp.stack([jnp.any(jnp.stack([role[r] for r, _, _ in norm]), axis=0)
                          for norm in self.index])

    def _index_array(self) -> np.ndarray:
        # padded [N, max arity, 3] so that institutions with the same qualifiers share code
        width = max((len(ix) for ix in self.index), default=1)
        array = np.zeros((len(self.index), width, 3), dtype=np.int32)
        for n, norm in enumerate(self.index):
            array[n, : len(norm)] = norm
        return array

    def _traced_index(self):
        array = jnp.asarray(self._index_array())
        return tuple(tuple(tuple(array[n, i]) for i in range(len(norm)))
                     for n, norm in enumerate(self.index))

    def run(self, masks: GroundingMasks, frames: Frame) -> tuple[jax.Array, jax.Array]:
        """States after every prefix of stacked frames (``active[T, A, B]``, ...): ns[T, N]."""
        return _run(self.program, self._traced_index(), masks, dict(frames))

    def run_indexed(self, masks: GroundingMasks, table: Frame, frame_ids) -> tuple[jax.Array, jax.Array]:
        """As :meth:`run` for a trajectory stored as distinct frames ``table[U, ...]`` and the
        frame id of each step."""
        return _run_indexed(self.program, self._traced_index(), masks, dict(table),
                            jnp.asarray(frame_ids, dtype=jnp.int32))
