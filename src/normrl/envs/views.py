"""Standard and abstract views: the observation and action layouts, selected by the grounding.

Both views share one layout (the Unity ML-Agents ray-perception layout, then the agent's own
state)::

    for each of the R rays:  tags[T] (one-hot of what the ray hit) | missed | distance
    heading (sin, cos) | motion (dy, dx) | executed[E] | near[T'] | has[T'] [| at[T']]

* ``standard``: tags are the domain's objects (every item type, the register, the door, ...)
  plus one "obstacle" tag (walls, shelves): T = O + 1; E = B (every behavior); near and has
  are per object (T' = O). Size ``R (O + 3) + 4 + B + 2 O``: it grows with the domain.
* ``abstract`` (docs/semantics.md §6): tags are the institution's arts, "other item" and
  "obstacle": T = M + 2, where an object counts as each art the grounding maps to it, an
  ungrounded item as "other item" and any other ungrounded object as "obstacle"; E = K (which
  acts were executed); near and has per art plus "other item" (T' = M + 1). Size
  ``R (M + 4) + 4 + K + 2 (M + 1)``: it depends on the institution alone.

``at[T']`` is there only in environments built with ``observe_at=True``: the relation the
spatial norms read (Chebyshev distance 1), which the paper's feature list leaves out. Without
it, a robot cannot always tell a transfer from 2 cells from one at the register.

Actions: ``standard`` = every behavior of the agent; ``abstract`` = the movement primitives,
then one action per institution act, which performs the first of the agent's behaviors the
grounding maps that act to.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from normrl._names import VIEWS, View  # noqa: F401 - re-exported
from normrl.grounding import GroundingMasks


def check_view(view: str) -> View:
    if view not in VIEWS:
        raise ValueError(f"unknown view '{view}'; expected standard or abstract")
    return view  # type: ignore[return-value]


def num_tags(view: View, num_objects: int, num_arts: int) -> int:
    return num_objects + 1 if view == "standard" else num_arts + 2


def observation_size(view: View, *, rays: int, num_objects: int, num_behaviors: int,
                     num_arts: int, num_acts: int, observe_at: bool = False) -> int:
    tags = num_tags(view, num_objects, num_arts)
    executed = num_behaviors if view == "standard" else num_acts
    per_object = num_objects if view == "standard" else num_arts + 1
    return rays * (tags + 2) + 4 + executed + (3 if observe_at else 2) * per_object


def _abstract_objects(masks: GroundingMasks, is_item: jax.Array, num_arts: int) -> jax.Array:
    """float32[O, M + 2]: each object's abstract tags (arts | other item | obstacle)."""
    arts = masks.target[:num_arts].T  # [O, M]
    grounded = jnp.any(arts, axis=1)
    return jnp.concatenate([arts, (is_item & ~grounded)[:, None],
                            (~is_item & ~grounded)[:, None]], axis=1).astype(jnp.float32)


def tag_table(view: View, masks: GroundingMasks, is_item: jax.Array, num_arts: int) -> jax.Array:
    """float32[2 + O, T]: the tags of each cell code (0 floor, 1 obstacle, 2 + o object o)."""
    num_objects = is_item.shape[0]
    if view == "standard":
        objects = jnp.eye(num_objects + 1, dtype=jnp.float32)[:num_objects]
    else:
        objects = _abstract_objects(masks, is_item, num_arts)
    tags = objects.shape[1]
    floor = jnp.zeros((1, tags), jnp.float32)
    obstacle = jnp.zeros((1, tags), jnp.float32).at[0, -1].set(1.0)
    return jnp.concatenate([floor, obstacle, objects], axis=0)


def per_object(view: View, values: jax.Array, masks: GroundingMasks, is_item: jax.Array,
               num_arts: int) -> jax.Array:
    """``near`` / ``has`` (bool[O]) in the view: per object, or per art + other item."""
    if view == "standard":
        return values.astype(jnp.float32)
    tags = _abstract_objects(masks, is_item, num_arts)[:, :-1]  # drop "obstacle"
    return jnp.any(values[:, None] & (tags > 0), axis=0).astype(jnp.float32)


def executed_view(view: View, executed: jax.Array, masks: GroundingMasks) -> jax.Array:
    if view == "standard":
        return executed.astype(jnp.float32)
    return jnp.any(masks.act & executed[None, :], axis=1).astype(jnp.float32)


def observation(view: View, *, table: jax.Array, hit_code: jax.Array, hit_dist: jax.Array,
                heading: jax.Array, motion: jax.Array, executed: jax.Array, near: jax.Array,
                has: jax.Array, masks: GroundingMasks, is_item: jax.Array,
                num_arts: int, at: jax.Array | None = None) -> jax.Array:
    """float32[D]. ``hit_code`` int[R] is the cell code each ray hit (0 = missed) and
    ``hit_dist`` float[R] its normalised distance (1 when missed); ``at`` (bool[O]) is
    appended when given."""
    missed = hit_code == 0
    rays = jnp.concatenate([table[hit_code], missed[:, None].astype(jnp.float32),
                            hit_dist[:, None]], axis=1).reshape(-1)
    angle = heading.astype(jnp.float32) * (jnp.pi / 4)
    relations = (near, has) if at is None else (near, has, at)
    return jnp.concatenate([
        rays, jnp.stack([jnp.sin(angle), jnp.cos(angle)]), motion.astype(jnp.float32),
        executed_view(view, executed, masks),
        *(per_object(view, r, masks, is_item, num_arts) for r in relations)])


def num_actions(view: View, num_behaviors: int, movement: tuple[int, ...], num_acts: int) -> int:
    return num_behaviors if view == "standard" else len(movement) + num_acts


def action_behaviors(view: View, masks: GroundingMasks, can: jax.Array,
                     movement: tuple[int, ...]) -> jax.Array:
    """int32[num_actions]: the behavior each action performs (-1: the act grounds no behavior
    of this agent, so the action does nothing)."""
    if view == "standard":
        return jnp.arange(can.shape[0], dtype=jnp.int32)
    usable = masks.act & can[None, :]  # [K, B]
    acts = jnp.where(jnp.any(usable, axis=1), jnp.argmax(usable, axis=1), -1)
    return jnp.concatenate([jnp.asarray(movement, jnp.int32), acts.astype(jnp.int32)])


def action_names(view: View, behaviors: tuple[str, ...], movement: tuple[int, ...],
                 acts: tuple[str, ...]) -> tuple[str, ...]:
    if view == "standard":
        return behaviors
    return tuple(behaviors[b] for b in movement) + acts
