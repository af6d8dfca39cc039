"""A pure step function memoised as an automaton, for the NumPy backend.

A monitor's state (its summaries, norm states and, in the wrappers, the reward carry) is a
few booleans, so an episode visits few distinct states, and a labeling visits few distinct
frames. :class:`Automaton` computes ``step(state, frame)`` with the qualifiers' own code the
first time a (state, frame) pair occurs and remembers the result, so a repeated pair costs a
dictionary lookup. The result is the same as stepping every time because qualifiers are pure
functions of (summary, frame); past ``limit`` distinct states (a qualifier that counts, say)
new states are stepped without being remembered.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable, Sequence
from typing import Any

import numpy as np

LIMIT = 1 << 16
"""Distinct states remembered per automaton."""


def leaves(tree: Any) -> list[Any]:
    """The arrays of nested dicts, tuples and lists, in a fixed order."""
    if isinstance(tree, dict):
        return [leaf for key in sorted(tree) for leaf in leaves(tree[key])]
    if isinstance(tree, (tuple, list)):
        return [leaf for item in tree for leaf in leaves(item)]
    return [tree]


def stack_trees(trees: Sequence[Any]) -> Any:
    """Trees of equal structure stacked leaf by leaf along a new leading axis."""
    first = trees[0]
    if isinstance(first, dict):
        return {k: stack_trees([t[k] for t in trees]) for k in first}
    if isinstance(first, (tuple, list)):
        parts = [stack_trees([t[i] for t in trees]) for i in range(len(first))]
        return type(first)(*parts) if hasattr(first, "_fields") else type(first)(parts)
    return np.stack([np.asarray(t) for t in trees])


def index_tree(tree: Any, i: int) -> Any:
    """Entry ``i`` of every leaf of a stacked tree."""
    if isinstance(tree, dict):
        return {k: index_tree(v, i) for k, v in tree.items()}
    if isinstance(tree, (tuple, list)):
        parts = [index_tree(v, i) for v in tree]
        return type(tree)(*parts) if hasattr(tree, "_fields") else type(tree)(parts)
    return tree[i]


def state_key(state: Any) -> bytes:
    return b"".join(np.asarray(leaf).tobytes() for leaf in leaves(state))


class Node:
    """One distinct state; ``edges`` maps a frame key to (next node, output) once seen."""

    __slots__ = ("edges", "state")

    def __init__(self, state: Any, remembered: bool):
        self.state = state
        self.edges: dict[Hashable, tuple[Node, Any]] | None = {} if remembered else None


class Automaton:
    """``step(state, frame) -> (state, output)`` memoised on (state, frame key).

    ``batch_step``, if given, is the same function on states and frames stacked along a
    leading axis; :meth:`advance_many` then computes all unseen pairs in one call.
    ``finish(output)``, if given, turns each step's output into what is remembered (what
    the caller needs of it, computed once per edge).
    """

    def __init__(self, step: Callable[[Any, Any], tuple[Any, Any]], initial: Any,
                 batch_step: Callable[[Any, Any], tuple[Any, Any]] | None = None,
                 finish: Callable[[Any], Any] | None = None, limit: int = LIMIT):
        self._step, self._batch_step, self.limit = step, batch_step, limit
        self._finish = finish or (lambda output: output)
        self._nodes: dict[bytes, Node] = {}
        self.initial = self._node(initial)

    def _node(self, state: Any) -> Node:
        key = state_key(state)
        node = self._nodes.get(key)
        if node is None:
            node = Node(state, remembered=len(self._nodes) < self.limit)
            if node.edges is not None:
                self._nodes[key] = node
        return node

    @property
    def size(self) -> int:
        return len(self._nodes)

    def advance(self, node: Node, key: Hashable,
                make_frame: Callable[[Hashable], Any]) -> tuple[Node, Any]:
        """(the node after the frame of ``key``, the step's output); ``make_frame(key)`` is
        called only for a pair not seen before."""
        edges = node.edges
        if edges is not None:
            edge = edges.get(key)
            if edge is not None:
                return edge
        state, output = self._step(node.state, make_frame(key))
        edge = (self._node(state), self._finish(output))
        if edges is not None:
            edges[key] = edge
        return edge

    def advance_many(self, nodes: Sequence[Node], keys: Sequence[Hashable],
                     frames: Callable[[list[int]], Any]) -> list[tuple[Node, Any]]:
        """:meth:`advance` for many nodes; ``frames(indices)`` gives the stacked frames of the
        unseen pairs, which one ``batch_step`` call computes."""
        edges: list[Any] = []
        missing = []
        for i, (node, key) in enumerate(zip(nodes, keys)):
            known = node.edges
            edge = known.get(key) if known is not None else None
            if edge is None:
                missing.append(i)
            edges.append(edge)
        if missing:
            states = stack_trees([nodes[i].state for i in missing])
            states, outputs = self._batch_step(states, frames(missing))
            for j, i in enumerate(missing):
                edge = (self._node(index_tree(states, j)),
                        self._finish(index_tree(outputs, j)))
                edges[i] = edge
                if nodes[i].edges is not None:
                    nodes[i].edges[keys[i]] = edge
        return edges



class Table:
    """``step`` memoised as integer tables, so that a batch of (state, frame) pairs seen
    before advances with a few NumPy gathers and no Python loop over the batch.

    States and frame keys are numbered as they first occur; ``edge[s, f]`` numbers the
    transition from 1 (0 until it is computed). :meth:`step` returns the next states' numbers,
    ``finish(output)`` of each transition and ``describe(state)`` of each next state, all
    gathered from arrays built when a transition is first computed (by one ``batch_step``
    call for all the batch's unseen pairs). Past ``limit`` cells the table is emptied, keeping
    the batch's states and frames, and refilled as it is used: it is a cache, and a
    transition computed again gives the same result, since the step is a pure function.
    """

    def __init__(self, batch_step: Callable[[Any, Any], tuple[Any, Any]], initial: Any,
                 make_frame: Callable[[Hashable], Any], finish: Callable[[Any], tuple],
                 describe: Callable[[Any], tuple], limit: int = 1 << 22):
        self._batch_step, self._make_frame, self.limit = batch_step, make_frame, limit
        self._finish, self._describe = finish, describe
        self._initial = initial
        self.initial = 0
        """The initial state's number (it keeps it when the table is emptied)."""
        self._clear()

    def _clear(self) -> None:
        self._states: list[Any] = []
        self._state_ids: dict[bytes, int] = {}
        self._state_rows: list[tuple] = []
        self._keys: list[Hashable] = []
        self._frame_ids: dict[Hashable, int] = {}
        self._edge = np.zeros((16, 16), np.int32)
        self._next: list[int] = []
        self._edge_rows: list[tuple] = []
        self._add_state(self._initial)
        self._build()

    @property
    def size(self) -> tuple[int, int, int]:
        """(states, frames, transitions) remembered."""
        return len(self._states), len(self._keys), len(self._next)

    def state_outputs(self, sids: np.ndarray) -> list[np.ndarray]:
        """``describe`` of the states ``sids``, gathered."""
        return [out[sids] for out in self._state_out]

    def _add_state(self, state: Any) -> int:
        key = state_key(state)
        sid = self._state_ids.get(key)
        if sid is None:
            sid = self._state_ids[key] = len(self._states)
            self._states.append(state)
            self._state_rows.append(tuple(np.asarray(x) for x in self._describe(state)))
        return sid

    def _fit(self, states: int, frames: int, force: bool = False) -> bool:
        """Grow ``edge`` to hold ``states`` x ``frames``; False if that passes ``limit``
        (unless ``force``)."""
        rows, cols = self._edge.shape
        if states <= rows and frames <= cols:
            return True
        while rows < states:
            rows *= 2
        while cols < frames:
            cols *= 2
        if rows * cols > self.limit and not force:
            return False
        grown = np.zeros((rows, cols), np.int32)
        grown[:self._edge.shape[0], :self._edge.shape[1]] = self._edge
        self._edge = grown
        return True

    def _build(self) -> None:
        # transition 0 stands for "not computed" and is never read
        self._next_array = np.array([0, *self._next], np.intp)
        self._edge_out = [np.array((col[0], *col)) for col in zip(*self._edge_rows)]
        self._state_out = [np.stack(col) for col in zip(*self._state_rows)]

    def _frames(self, keys: Sequence[Hashable]) -> list[int | None]:
        get = self._frame_ids.get
        return [get(k) for k in keys]

    def step(self, sids: np.ndarray, keys: Sequence[Hashable]) -> tuple[np.ndarray, list, list]:
        """(next state numbers, ``finish`` of each transition, ``describe`` of each next
        state), gathered for the batch of states ``sids`` (numbers this table gave) and frame
        keys ``keys``."""
        fids = self._frames(keys)
        if None in fids:
            new = len({k for k, f in zip(keys, fids) if f is None})
            if not self._fit(len(self._states), len(self._keys) + new):
                sids = self._restart_with(sids, keys)
            for k in keys:
                if k not in self._frame_ids:
                    self._frame_ids[k] = len(self._keys)
                    self._keys.append(k)
            self._fit(len(self._states), len(self._keys), force=True)
            fids = self._frames(keys)
        fids = np.array(fids, np.intp)
        edges = self._edge[sids, fids]
        if np.count_nonzero(edges) < len(edges):
            edges = self._fill(sids, fids, edges, keys)
        after = self._next_array[edges]
        return (after, [out[edges] for out in self._edge_out],
                [out[after] for out in self._state_out])

    def _fill(self, sids: np.ndarray, fids: np.ndarray, edges: np.ndarray,
              keys: Sequence[Hashable]) -> np.ndarray:
        unseen = edges == 0
        pairs = list(dict.fromkeys(zip(sids[unseen].tolist(), fids[unseen].tolist())))
        if not self._fit(len(self._states) + len(pairs), len(self._keys)):
            sids = self._restart_with(sids, keys)
            fids = np.array(self._frames(keys), np.intp)
            pairs = list(dict.fromkeys(zip(sids.tolist(), fids.tolist())))
            self._fit(len(self._states) + len(pairs), len(self._keys), force=True)
        states = stack_trees([self._states[s] for s, _ in pairs])
        frames = stack_trees([self._make_frame(self._keys[f]) for _, f in pairs])
        states, outputs = self._batch_step(states, frames)
        for j, (s, f) in enumerate(pairs):
            self._edge[s, f] = len(self._next) + 1
            self._next.append(self._add_state(index_tree(states, j)))
            self._edge_rows.append(tuple(np.asarray(x) for x in
                                         self._finish(index_tree(outputs, j))))
        self._build()
        return self._edge[sids, fids]

    def _restart_with(self, sids: np.ndarray, keys: Sequence[Hashable]) -> np.ndarray:
        """Empty the table but for the initial state, the batch's states and its frame keys;
        the states' new numbers."""
        states = self._states
        self._clear()
        renumbered = np.array([self._add_state(states[s]) for s in sids.tolist()], np.intp)
        for k in dict.fromkeys(keys):
            self._frame_ids[k] = len(self._keys)
            self._keys.append(k)
        self._fit(len(self._states), len(self._keys), force=True)
        self._build()
        return renumbered
