"""The reference evaluator: each qualifier's F and V applied literally to a whole prefix.

This module is the specification of norm states (docs/semantics.md §4). It favours
clarity over speed: quantifiers are Python ``all``/``any`` over the grounded sets
and over time, exactly as the definitions read. The incremental monitor
(:mod:`normrl.monitor`) must agree with it after every prefix; the property tests check that.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from normrl.semantics.qualifiers import get_qualifier

NEUTRAL, FULFILLED, VIOLATED = 0, 1, 2
STATE_LETTERS = "nfv"

Frame = Mapping[str, np.ndarray]


@dataclass(frozen=True)
class GroundedTriple:
    """A triple after grounding: the indices of its agents ``A_r``, behaviors ``B_α`` and
    objects ``O_κ``."""

    agents: tuple[int, ...]
    behaviors: tuple[int, ...]
    objects: tuple[int, ...]

    @property
    def pairs(self) -> list[tuple[int, int]]:
        """Every (agent, behavior) that could activate this triple."""
        return [(a, b) for a in self.agents for b in self.behaviors]


class Prefix:
    """A trajectory prefix ``τ(0..t)``: one frame (class name → bool array) per step."""

    def __init__(self, frames: Sequence[Frame]):
        self.frames = list(frames)

    def __len__(self) -> int:
        return len(self.frames)

    @property
    def times(self) -> range:
        return range(len(self.frames))

    def act(self, agent: int, behavior: int, t: int) -> bool:
        """``active[a, b]`` at step t."""
        return bool(self.frames[t]["active"][agent, behavior])

    def use(self, agent: int, behavior: int, t: int, objects: Sequence[int]) -> bool:
        """∃o∈objects: ``used[a, b, o]`` at step t."""
        return any(bool(self.frames[t]["used"][agent, behavior, o]) for o in objects)

    def at(self, agent: int, t: int, objects: Sequence[int]) -> bool:
        """∃o∈objects: ``at[a, o]`` at step t."""
        return any(bool(self.frames[t]["at"][agent, o]) for o in objects)

    def value(self, cls: str, t: int, *index: int) -> bool:
        """Any other boolean class, e.g. ``value("has", t, a, o)``."""
        return bool(self.frames[t][cls][index])


def norm_state(qualifier: str, prefix: Prefix, triples: Sequence[GroundedTriple]) -> int:
    """``ns`` of one norm on a prefix: 0 (n), 1 (f) or 2 (v)."""
    definition = get_qualifier(qualifier)
    if definition is None:
        raise KeyError(qualifier)
    fulfilled, violated = definition.reference(prefix, tuple(triples))
    if fulfilled and violated:
        raise AssertionError(f"{qualifier}: F and V both hold, which the semantics forbids")
    return VIOLATED if violated else FULFILLED if fulfilled else NEUTRAL


def evaluate_prefixes(norms: Sequence[tuple[str, Sequence[GroundedTriple]]],
                      frames: Sequence[Frame]) -> np.ndarray:
    """``ns`` after every prefix ``τ(0..t)``, re-evaluated from scratch at each t: int8[T, N]."""
    states = np.zeros((len(frames), len(norms)), dtype=np.int8)
    for t in range(len(frames)):
        prefix = Prefix(frames[: t + 1])
        for n, (qualifier, triples) in enumerate(norms):
            states[t, n] = norm_state(qualifier, prefix, triples)
    return states
