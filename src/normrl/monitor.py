"""The incremental monitor: norm states after every step in O(1) per step, on JAX or NumPy.

It is an optimisation of :mod:`normrl.semantics.reference` and must agree with it on every prefix.
The institution fixes the program (which qualifier each norm applies, which triples);
the grounding masks are data carried in the state. On the JAX backend ``init``/``step`` are
jit-able and vmap-able over a batch of environments that each have their own grounding, and
a new grounding never recompiles. On the NumPy backend the same qualifier code runs eagerly:
nothing compiles, and a step costs microseconds.

    monitor = Monitor(institution)                     # backend="jax"; or backend="numpy"
    state = monitor.init(masks)                        # ns of the empty prefix
    state, ns, final = monitor.step(state, frame)
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import cache, partial
from typing import Any, NamedTuple

import numpy as np

from normrl.grounding import GroundingMasks
from normrl.institution.model import Institution
from normrl.semantics.automaton import Automaton
from normrl.semantics.ops import TripleMasks
from normrl.semantics.qualifiers import Qualifier, get_qualifier
from normrl.semantics.reference import FULFILLED, NEUTRAL, VIOLATED
from normrl.semantics.xp import ArrayNamespace, jax_namespace, namespace

Frame = Mapping[str, Any]
MIN_BUCKET = 64
"""The JAX path pads a trajectory to a power of two at least this long, so that verifying
many lengths compiles once per bucket."""


class MonitorState(NamedTuple):
    """Per norm: its triples' masks, its summary, its current state and finality."""

    triples: tuple[tuple[TripleMasks, ...], ...]
    summaries: tuple[Any, ...]
    ns: Any  # int8[N]: 0 n, 1 f, 2 v
    final: Any  # bool[N]


def _encode(fulfilled, violated, xp: ArrayNamespace):
    return xp.where(violated, VIOLATED, xp.where(fulfilled, FULFILLED, NEUTRAL)).astype(xp.int8)


def _gather(masks: GroundingMasks, index, xp: ArrayNamespace) -> TripleMasks:
    role, act, target = index
    return TripleMasks(xp.asarray(masks.role)[role], xp.asarray(masks.act)[act],
                       xp.asarray(masks.target)[target])


def _verdicts(program, triples, summaries, xp: ArrayNamespace):
    results = [q.verdict(s, t, xp) for q, s, t in zip(program, summaries, triples)]
    fulfilled = xp.stack([f for f, _, _ in results])
    violated = xp.stack([v for _, v, _ in results])
    final = xp.stack([xp.asarray(fin, dtype=xp.bool) for _, _, fin in results])
    ns = _encode(fulfilled, violated, xp)
    if ns.ndim > 1:  # summaries with a leading batch axis: [N, batch] -> [batch, N]
        ns, final = ns.T, final.T
    return ns, final


def triple_masks(index, masks: GroundingMasks, xp: ArrayNamespace | None = None):
    """Each norm's triples' masks: ``index[n][i]`` = (role, act, target) row of triple i of
    norm n (ints or traced)."""
    xp = xp or jax_namespace()
    return tuple(tuple(_gather(masks, ix, xp) for ix in norm_index) for norm_index in index)


def init_state(program: tuple[Qualifier, ...], index, masks: GroundingMasks,
               xp: ArrayNamespace | None = None) -> MonitorState:
    """The state of the empty prefix (``index`` as :func:`triple_masks` takes it)."""
    xp = xp or jax_namespace()
    triples = triple_masks(index, masks, xp)
    summaries = tuple(q.init(t, xp) for q, t in zip(program, triples))
    ns, final = _verdicts(program, triples, summaries, xp)
    return MonitorState(triples, summaries, ns, final)


def step_state(program: tuple[Qualifier, ...], state: MonitorState, frame: Frame,
               xp: ArrayNamespace | None = None):
    """Fold in one frame. On NumPy, ``frame`` and the summaries may carry a leading batch axis
    (the triples stay unbatched); ns is then ``[batch, N]``."""
    xp = xp or jax_namespace()
    summaries = tuple(q.update(s, frame, t, xp)
                      for q, s, t in zip(program, state.summaries, state.triples))
    ns, final = _verdicts(program, state.triples, summaries, xp)
    return MonitorState(state.triples, summaries, ns, final), ns, final


@cache
def _jax_runners():
    """(run, run_indexed): ``lax.scan`` over a trajectory, jitted once per program."""
    # lazy: the NumPy backend runs without JAX
    import jax

    xp = jax_namespace()

    @partial(jax.jit, static_argnums=0)
    def run(program, index, masks, frames):
        def body(state, frame):
            state, ns, final = step_state(program, state, frame, xp)
            return state, (ns, final)

        _, (ns, final) = jax.lax.scan(body, init_state(program, index, masks, xp), frames)
        return ns, final

    @partial(jax.jit, static_argnums=0)
    def run_indexed(program, index, masks, table, frame_ids):
        def body(state, frame_id):
            frame = {cls: values[frame_id] for cls, values in table.items()}
            state, ns, final = step_state(program, state, frame, xp)
            return state, (ns, final)

        _, (ns, final) = jax.lax.scan(body, init_state(program, index, masks, xp), frame_ids)
        return ns, final

    return run, run_indexed


def bucket(steps: int) -> int:
    """The padded length the JAX path compiles for: a power of two, at least MIN_BUCKET."""
    return max(MIN_BUCKET, 1 << max(steps - 1, 0).bit_length())


class Monitor:
    """The incremental monitor of one institution (any domain, any grounding).

    ``backend="jax"`` (jit, vmap, scan; the environments use it) or ``"numpy"`` (eager,
    nothing compiles; the wrappers and ``normrl verify`` use it). JAX is imported only for
    the former."""

    def __init__(self, institution: Institution, backend: str = "jax"):
        self.institution = institution
        self.backend = backend
        self.xp = namespace(backend)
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
        return init_state(self.program, self.index, masks, self.xp)

    def triples(self, masks: GroundingMasks) -> tuple[tuple[TripleMasks, ...], ...]:
        """The ``triples`` of a state of this grounding (they change only with it)."""
        return triple_masks(self.index, masks, self.xp)

    def step(self, state: MonitorState, frame: Frame) -> tuple[MonitorState, Any, Any]:
        """Fold in one frame: ``(state, ns int8[N], final bool[N])``."""
        return step_state(self.program, state, frame, self.xp)

    def norm_agents(self, masks: GroundingMasks) -> Any:
        """bool[N, A]: the agents grounded to the roles each norm's triples name."""
        xp = self.xp
        role = xp.asarray(masks.role)
        if not self.index:
            return xp.zeros((0, role.shape[-1]), dtype=xp.bool)
        return xp.stack([xp.any(xp.stack([role[r] for r, _, _ in norm]), axis=0)
                         for norm in self.index])

    def _index_array(self) -> np.ndarray:
        # padded [N, max arity, 3] so that institutions with the same qualifiers share code
        width = max((len(ix) for ix in self.index), default=1)
        array = np.zeros((len(self.index), width, 3), dtype=np.int32)
        for n, norm in enumerate(self.index):
            array[n, : len(norm)] = norm
        return array

    def _traced_index(self):
        array = self.xp.asarray(self._index_array())
        return tuple(tuple(tuple(array[n, i]) for i in range(len(norm)))
                     for n, norm in enumerate(self.index))

    def run(self, masks: GroundingMasks, frames: Frame) -> tuple[Any, Any]:
        """States after every prefix of stacked frames (``active[T, A, B]``, ...): ns[T, N]."""
        frames = dict(frames)
        if self.backend == "jax":
            return _jax_runners()[0](self.program, self._traced_index(), masks, frames)
        steps = len(next(iter(frames.values()))) if frames else 0
        state, rows = self.init(masks), []
        for t in range(steps):
            state, ns, final = self.step(state, {cls: v[t] for cls, v in frames.items()})
            rows.append((ns, final))
        return _stack_rows(rows, self.num_norms)

    def run_indexed(self, masks: GroundingMasks, table: Frame, frame_ids) -> tuple[Any, Any]:
        """As :meth:`run` for a trajectory stored as distinct frames ``table[U, ...]`` and the
        frame id of each step. On JAX the length and the table are padded to :func:`bucket`
        sizes (a causal scan: padding cannot change the steps before it), so that trajectories
        of many lengths share a compilation; on NumPy nothing compiles and each
        (state, frame) pair is computed once (:mod:`.automaton`)."""
        frame_ids = np.asarray(frame_ids, dtype=np.int32)
        if self.backend == "jax":
            # lazy: the NumPy backend runs without JAX
            import jax.numpy as jnp

            steps = len(frame_ids)
            padded = np.zeros(bucket(steps), np.int32)
            padded[:steps] = frame_ids
            rows = {cls: np.asarray(v) for cls, v in table.items()}
            size = bucket(max((len(v) for v in rows.values()), default=1))  # distinct frames too
            rows = {cls: np.concatenate([v, np.zeros((size - len(v), *v.shape[1:]), v.dtype)])
                    for cls, v in rows.items()}
            ns, final = _jax_runners()[1](self.program, self._traced_index(), masks, rows,
                                          jnp.asarray(padded))
            return ns[:steps], final[:steps]
        starts = np.flatnonzero(np.diff(frame_ids, prepend=-1)) if len(frame_ids) else []
        lengths = np.diff(np.append(starts, len(frame_ids)))
        return self.run_runs(masks, table, frame_ids[starts], lengths)

    def run_runs(self, masks: GroundingMasks, table: Frame, run_frame, run_length):
        """NumPy: ns and final after every step of runs of identical frames (``run_frame[R]``
        repeated ``run_length[R]`` times). A run costs its steps until the state stops changing."""
        table = {cls: np.asarray(v) for cls, v in table.items()}
        state = self.init(masks)
        triples = state.triples

        def step(carried, frame_id):
            summaries, _, _ = carried
            frame = {cls: values[frame_id] for cls, values in table.items()}
            after, ns, final = self.step(MonitorState(triples, summaries, None, None), frame)
            return (after.summaries, ns, final), None

        automaton = Automaton(step, (state.summaries, state.ns, state.final))
        node, last, rows, counts = automaton.initial, None, [], []
        for frame_id, length in zip(np.asarray(run_frame).tolist(),
                                    np.asarray(run_length).tolist()):
            done = 0
            while done < length:
                following, _ = automaton.advance(node, frame_id, int)
                # at a fixed point the rest of the run repeats the same state
                repeat = length - done if following is node else 1
                if following is last:
                    counts[-1] += repeat
                else:
                    rows.append(following.state[1:])
                    counts.append(repeat)
                node = last = following
                done += repeat
        ns, final = _stack_rows(rows, self.num_norms)
        counts = np.asarray(counts, dtype=np.int64)
        return np.repeat(ns, counts, axis=0), np.repeat(final, counts, axis=0)


def _stack_rows(rows, num_norms: int) -> tuple[np.ndarray, np.ndarray]:
    if not rows:
        return np.zeros((0, num_norms), np.int8), np.zeros((0, num_norms), bool)
    return (np.stack([np.asarray(ns) for ns, _ in rows]).astype(np.int8),
            np.stack([np.asarray(final) for _, final in rows]).astype(bool))
