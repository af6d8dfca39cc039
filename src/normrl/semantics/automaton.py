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
