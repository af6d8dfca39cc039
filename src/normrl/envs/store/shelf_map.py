"""A store observation with a map of the search: what the robot has seen, and where it is.

A feed-forward policy on the store's rays cannot know which shelves it has already searched,
nor where the Goods stood once it is out of sight. :class:`ShelfMapObservation` appends to
each observation

    cell (y / H, x / W) | seen[S] | art[S]

for the S shelf cells of the layout: ``seen`` whether a ray has hit that shelf cell in this
episode, ``art`` whether the last ray that hit it showed an item grounded to the art (Goods,
read off the observation's own ray tags). Everything it adds is a function of the episode's
observations and the robot's cell, so a robot that knows the map and its cell could keep it
itself: it is a memory, not a hint about the placement. It is not the paper's observation.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from normrl.envs.lattice import FREE, cast_rays
from normrl.envs.wrappers import ObservationWrapper
from normrl.functional.base import Environment


class MapState(NamedTuple):
    inner: Any  # the wrapped environment's state
    seen: jax.Array  # bool[S]: shelf cells a ray has hit in this episode
    art: jax.Array  # bool[S]: the last ray that hit the cell showed the art


def shelf_hits(world) -> np.ndarray:
    """int32[H, W, 8, R]: the shelf cell (index into ``world.layout.shelves``) each ray hits
    first from each cell and heading, -1 for none. Items stand only on shelf cells, which block
    a ray whether they hold one or not, so this does not depend on the placement."""
    base = np.asarray(world._base)
    shelves = world.layout.shelves
    marker = int(base.max()) + 1  # shelf cell i drawn as marker + i, above every other code
    codes = base.astype(np.int32)
    codes[shelves[:, 0], shelves[:, 1]] = marker + np.arange(len(shelves))
    h, w = base.shape
    ys, xs, hs = np.meshgrid(np.arange(h), np.arange(w), np.arange(8), indexing="ij")
    pos = jnp.asarray(np.stack([ys.ravel(), xs.ravel()], 1), jnp.int32)
    hit, _ = jax.vmap(cast_rays, in_axes=(None, None, None, 0, 0))(
        world._rays, world._caster.ray_length, jnp.asarray(codes), pos,
        jnp.asarray(hs.ravel(), jnp.int32))
    shelf = np.asarray(hit) - marker
    shelf = np.where((shelf >= 0) & (shelf < len(shelves)), shelf, -1)
    shelf = shelf.reshape(h, w, 8, -1)
    shelf[base != FREE] = -1  # the robot never stands there
    return shelf.astype(np.int32)


class ShelfMapObservation(ObservationWrapper):
    """Observations ``[D + 2 + 2 S]`` of a store (a world with a fixed ``layout``): the
    wrapped one, the robot's cell and the shelf map of the module docstring."""

    OWN = ("env", "_hits", "_shape", "_shelves", "_tags", "_column")

    def __init__(self, env: Environment, art: str = "Goods"):
        super().__init__(env)
        world = env.unwrapped
        if not hasattr(world, "layout") or not hasattr(world, "_caster"):
            raise ValueError(f"{env.name} has no fixed shelf layout; the shelf map needs one")
        if world.view != "abstract":
            raise ValueError("the shelf map reads the abstract view's ray tags; use the "
                             "abstract view")
        if art not in world.institution.arts:
            raise ValueError(f"the institution has no art '{art}' for the shelf map (arts: "
                             f"{', '.join(world.institution.arts)})")
        self.name = f"{env.name}, shelf map"
        self._hits = jnp.asarray(shelf_hits(world))
        self._shape = jnp.asarray(world._base.shape, jnp.float32)
        self._shelves = len(world.layout.shelves)
        self._tags = world.num_arts + 4  # per ray: arts | other item | obstacle | missed | dist
        self._column = world.institution.arts.index(art)

    def _remember(self, obs, state, seen, art):
        world = self.env.unwrapped_state(state)
        shelf = self._hits[world.pos[0], world.pos[1], world.heading]  # [R]
        rays = obs[:shelf.shape[0] * self._tags].reshape(shelf.shape[0], self._tags)
        index = jnp.where(shelf >= 0, shelf, self._shelves)  # -1 -> out of range, dropped
        seen = seen.at[index].set(True, mode="drop")
        art = art.at[index].set(rays[:, self._column] > 0, mode="drop")
        cell = world.pos.astype(jnp.float32) / self._shape
        full = jnp.concatenate([obs, cell, seen.astype(jnp.float32), art.astype(jnp.float32)])
        return full, MapState(state, seen, art)

    def reset(self, key, params):
        obs, inner = self.env.reset(key, params)
        empty = jnp.zeros(self._shelves, bool)
        return self._remember(obs, inner, empty, empty)

    def step(self, key, state: MapState, action, params):
        obs, inner, reward, terminated, truncated, info = self.env.step(key, state.inner, action,
                                                                        params)
        obs, state = self._remember(obs, inner, state.seen, state.art)
        return obs, state, reward, terminated, truncated, info

    @property
    def observation_size(self) -> int:
        return self.env.observation_size + 2 + 2 * self._shelves

