"""The few array operations the monitor summaries are written in.

Shapes: a frame has ``active[A, B]``, ``used[A, B, O]``, ``at[A, O]``; a triple's masks
are ``agents[A]``, ``behaviors[B]``, ``objects[O]`` (its grounded ``A_r``, ``B_α``, ``O_κ``).
"""

from __future__ import annotations

from typing import Any, NamedTuple

from normrl._lazy import jnp

Array = Any


class TripleMasks(NamedTuple):
    agents: Array
    behaviors: Array
    objects: Array

    @property
    def pairs(self) -> Array:
        """bool[A, B]: the (agent, behavior) pairs grounded to this triple."""
        return self.agents[:, None] & self.behaviors[None, :]


def activations(frame: dict, triple: TripleMasks) -> Array:
    """bool[A, B]: grounded (a, b) active at this step."""
    return frame["active"] & triple.pairs


def uses(frame: dict, triple: TripleMasks) -> Array:
    """bool[A, B]: (a, b) uses some object grounded to the triple's art at this step."""
    return jnp.any(frame["used"] & triple.objects[None, None, :], axis=-1)


def at_target(frame: dict, triple: TripleMasks) -> Array:
    """bool[A]: agent a is at some object grounded to the triple's art at this step."""
    return jnp.any(frame["at"] & triple.objects[None, :], axis=-1)


def all_agents(done: Array, triple: TripleMasks) -> Array:
    """∀a∈A_r: done[a]."""
    return jnp.all(done | ~triple.agents)


def all_pairs(seen: Array, triple: TripleMasks) -> Array:
    """∀(a, b)∈A_r×B_α: seen[a, b]."""
    return jnp.all(seen | ~triple.pairs)
