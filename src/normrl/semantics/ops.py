"""The few array operations the monitor summaries are written in, for any array namespace
``xp`` (:mod:`.xp`).

Shapes: a frame has ``active[A, B]``, ``used[A, B, O]``, ``at[A, O]``; a triple's masks
are ``agents[A]``, ``behaviors[B]``, ``objects[O]`` (its grounded ``A_r``, ``B_α``, ``O_κ``).
Frames may carry leading batch axes; every reduction is over trailing axes.
"""

from __future__ import annotations

from typing import Any, NamedTuple

Array = Any
PAIR_AXES = (-2, -1)
"""The (agent, behavior) axes of an ``active[..., A, B]`` array."""


class TripleMasks(NamedTuple):
    agents: Array
    behaviors: Array
    objects: Array

    @property
    def pairs(self) -> Array:
        """bool[A, B]: the (agent, behavior) pairs grounded to this triple."""
        return self.agents[..., :, None] & self.behaviors[..., None, :]


def activations(frame: dict, triple: TripleMasks) -> Array:
    """bool[A, B]: grounded (a, b) active at this step."""
    return frame["active"] & triple.pairs


def uses(frame: dict, triple: TripleMasks, xp) -> Array:
    """bool[A, B]: (a, b) uses some object grounded to the triple's art at this step."""
    return xp.any(frame["used"] & triple.objects[..., None, None, :], axis=-1)


def at_target(frame: dict, triple: TripleMasks, xp) -> Array:
    """bool[A]: agent a is at some object grounded to the triple's art at this step."""
    return xp.any(frame["at"] & triple.objects[..., None, :], axis=-1)


def all_agents(done: Array, triple: TripleMasks, xp) -> Array:
    """∀a∈A_r: done[a]."""
    return xp.all(done | ~triple.agents, axis=-1)


def all_pairs(seen: Array, triple: TripleMasks, xp) -> Array:
    """∀(a, b)∈A_r×B_α: seen[a, b]."""
    return xp.all(seen | ~triple.pairs, axis=PAIR_AXES)


def any_pair(values: Array, xp) -> Array:
    """∃(a, b): values[a, b]."""
    return xp.any(values, axis=PAIR_AXES)
