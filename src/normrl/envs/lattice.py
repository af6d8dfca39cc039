"""The skeleton every lattice world shares, and its ray sensor and distance relations.

A lattice world is a plain label-emitting world: ``reset`` draws a start, ``step`` maps the
action to a behavior, applies the world's preconditions and effects and returns the next state
with the frame of the step (``info["frame"]``), reward 0 and the time limit as truncation. It
never calls the monitor: ``normrl.make`` returns it inside :func:`normrl.wrap`, which adds the
institution, the norm reward and the endings. Its observation and the abstract view's actions
read the episode's grounding, so the world's params carry one (``masks``) and :meth:`ground`
swaps in the wrapper's draw.

A world class writes only what is its own: ``start`` (the first state), ``transition`` (the
preconditions, the effects and the frame), ``sensed`` (what its rays see besides the static
base) and ``relations`` (``at``, ``near``, ``has``), plus its params class and constants. A
world with several agents (``AGENT_AXIS``) keeps a leading agent axis on every per-agent state
field, takes one action per agent and observes per agent; ``behavior`` maps the actions.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from normrl.envs import views
from normrl.functional.base import Environment, Params, State
from normrl.envs.rays import ray_table
from normrl.grounding import Grounding
from normrl.institution.model import Institution

FREE = 0  # cell code of floor; 1 is an obstacle, 2 + o object o
RAYS, RAY_LENGTH = 7, 12.0  # rays at -90, -60, ..., +90 degrees, up to 12 cells long
# (dy, dx) of the 8 headings, clockwise from north; y grows downwards
DIRECTIONS = ((-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1))


def default_grounding(institution: Institution, defaults: dict) -> Grounding:
    """A world's paper grounding ``defaults``, restricted to the institution's names."""
    names = {"roles": institution.roles, "acts": institution.acts, "arts": institution.arts}
    return Grounding.from_dict({part: {k: v for k, v in entries.items() if k in names[part]}
                                for part, entries in defaults.items()})


def world_frame(state, action, next_state, info: dict) -> dict:
    """The labeling of a lattice world: the frame its step emits."""
    return info["frame"]


class LatticeWorld(Environment[State, Params]):
    """What the lattice worlds share: the sizes and action names of both views (from the
    class's ``BEHAVIOR_NAMES``, ``MOVEMENT_BEHAVIORS`` and ``NUM_RAYS`` and the instance's
    ``view``, ``institution`` and ``domain``), params, reset, step, observation and time limit.
    """

    BEHAVIOR_NAMES: tuple[str, ...] = ()
    MOVEMENT_BEHAVIORS: tuple[int, ...] = ()
    NUM_RAYS: int = RAYS
    DEFAULT_GROUNDING: dict = {}
    PARAMS: Any = None  # the world's params class: masks, max_steps, transfer_range, ...
    observe_at: bool = False  # whether the observation ends with ``at`` (views.py)
    AGENT_AXIS: bool = False  # per-agent fields, actions and observations have an agent axis

    def setup(self, institution: Institution, domain, view: str, observe_at: bool,
              items: tuple[str, ...]) -> None:
        """The shared part of ``__init__``: ``items`` are the objects that count as items in
        the abstract view."""
        self.institution, self.domain = institution, domain
        self.view, self.observe_at = views.check_view(view), observe_at
        self._is_item = jnp.asarray([o in items for o in domain.objects])
        can = domain.can_matrix()
        self._can = jnp.asarray(can if self.AGENT_AXIS else can[0])
        self._rays = tuple(jnp.asarray(a) for a in ray_table(RAY_LENGTH, RAYS))
        self._dirs = jnp.asarray(DIRECTIONS, dtype=jnp.int32)

    @property
    def num_arts(self) -> int:
        return len(self.institution.arts)

    @property
    def observation_size(self) -> int:
        return views.observation_size(
            self.view, rays=self.NUM_RAYS, num_objects=len(self.domain.objects),
            num_behaviors=len(self.BEHAVIOR_NAMES), num_arts=self.num_arts,
            num_acts=len(self.institution.acts), observe_at=self.observe_at)

    @property
    def num_actions(self) -> int:
        return views.num_actions(self.view, len(self.BEHAVIOR_NAMES), self.MOVEMENT_BEHAVIORS,
                                 len(self.institution.acts))

    @property
    def action_names(self) -> tuple[str, ...]:
        return views.action_names(self.view, self.BEHAVIOR_NAMES, self.MOVEMENT_BEHAVIORS,
                                  self.institution.acts)

    # -- params ---------------------------------------------------------------------------
    def default_grounding(self) -> Grounding:
        """The paper's grounding of this domain, restricted to the institution's names."""
        return default_grounding(self.institution, self.DEFAULT_GROUNDING)

    def make_params(self, max_steps: int = 2000, transfer_range: int = 2, near_radius: int = 2,
                    grounding: Grounding | None = None, **world: Any):
        """The world's params; ``grounding`` (default: the paper's) is the one the
        observation reads when the world runs unwrapped."""
        masks = (grounding or self.default_grounding()).masks(self.institution, self.domain)
        return self.PARAMS(masks=jax.tree.map(jnp.asarray, masks),
                           max_steps=jnp.int32(max_steps),
                           transfer_range=jnp.int32(transfer_range),
                           near_radius=jnp.int32(near_radius), **self.world_params(**world))

    def world_params(self) -> dict:
        """The world's own params fields beyond the shared ones (as jnp scalars)."""
        return {}

    def default_params(self) -> Params:
        return self.make_params()

    def ground(self, params, masks):
        """``params`` with the episode's grounding (the wrapper calls it)."""
        return params.replace(masks=masks)

    # -- the protocol ---------------------------------------------------------------------
    def reset(self, key: jax.Array, params) -> tuple[jax.Array, State]:
        state = self.start(key, params)
        return self.observe(state, params), state

    def step(self, key: jax.Array, state, action: jax.Array, params):
        del key  # the lattice worlds are deterministic given their state
        state, frame = self.transition(state, self.behavior(action, params), params)
        truncated = state.t >= params.max_steps
        # the world pays nothing: the norm wrapper adds the norm reward (one per agent)
        reward = jnp.zeros(self._can.shape[:-1], jnp.float32)
        return (self.observe(state, params), state, reward, jnp.bool_(False), truncated,
                {"frame": frame})

    def behavior(self, action: jax.Array, params) -> jax.Array:
        """The behavior ``action`` performs (-1: none)."""
        return views.action_behaviors(self.view, params.masks, self._can,
                                      self.MOVEMENT_BEHAVIORS)[action]

    def observe(self, state, params) -> jax.Array:
        cells, codes = self.sensed(state)
        at, near, has = self.relations(state, params)
        table = views.tag_table(self.view, params.masks, self._is_item, self.num_arts)

        def one(pos, heading, motion, executed, near, has, at):
            hit_code, hit_dist = self._caster.cast(pos, heading, cells, codes)
            return views.observation(self.view, table=table, hit_code=hit_code,
                                     hit_dist=hit_dist, heading=heading, motion=motion,
                                     executed=executed, near=near, has=has, masks=params.masks,
                                     is_item=self._is_item, num_arts=self.num_arts,
                                     at=at if self.observe_at else None)

        own = (state.pos, state.heading, state.motion, state.executed, near, has, at)
        return jax.vmap(one)(*own) if self.AGENT_AXIS else one(*own)

    # -- what each world writes -----------------------------------------------------------
    def start(self, key: jax.Array, params) -> State:
        raise NotImplementedError

    def transition(self, state, behavior: jax.Array, params) -> tuple[State, dict]:
        """The preconditions and effects of ``behavior`` (-1: none): ``(next state, frame)``."""
        raise NotImplementedError

    def sensed(self, state) -> tuple[jax.Array, jax.Array]:
        """The changing cells the rays see (int[N, 2], a negative row for none) and their
        codes (int[N])."""
        raise NotImplementedError

    def relations(self, state, params) -> tuple[jax.Array, jax.Array, jax.Array]:
        """``(at, near, has)`` bool[O] (bool[A, O] with an agent axis) after the step."""
        raise NotImplementedError

    @staticmethod
    def one_agent_frame(active, used, at, has, near) -> dict:
        """A one-agent world's frame: every class with an agent axis of one."""
        return {"active": active[None], "used": used[None], "at": at[None],
                "has": has[None], "near": near[None]}


def cast_rays(rays: tuple[jax.Array, jax.Array, jax.Array], ray_length: float,
              codes: jax.Array, pos: jax.Array, heading: jax.Array):
    """``(hit_code int32[R], hit_dist float32[R])``: the first non-floor cell along each ray
    (code 0 and distance 1 when it sees nothing within ``ray_length``).

    ``rays`` = (offsets, dist, valid) from :func:`normrl.envs.rays.ray_table`.
    """
    offsets, dist, valid = (a[heading] for a in rays)
    cells = pos + offsets
    h, w = codes.shape
    inside = valid & (cells[..., 0] >= 0) & (cells[..., 0] < h) & (cells[..., 1] >= 0) \
        & (cells[..., 1] < w)
    seen = codes[jnp.clip(cells[..., 0], 0, h - 1), jnp.clip(cells[..., 1], 0, w - 1)]
    hit = inside & (seen != FREE)
    first = jnp.argmax(hit, axis=1)
    any_hit = jnp.any(hit, axis=1)
    rows = jnp.arange(offsets.shape[0])
    hit_code = jnp.where(any_hit, seen[rows, first].astype(jnp.int32), 0)
    hit_dist = jnp.where(any_hit, jnp.minimum(dist[rows, first] / ray_length, 1.0), 1.0)
    return hit_code, hit_dist


def absent_to_outside(cells: jax.Array, shape: tuple[int, int]) -> jax.Array:
    """Absent cells (a negative row) moved past the grid, so that a ``mode="drop"`` scatter
    drops them: a negative index would wrap around to the far corner instead."""
    return jnp.where(cells[:, :1] < 0, jnp.asarray(shape, cells.dtype), cells)


def chebyshev(cells: jax.Array, pos: jax.Array) -> jax.Array:
    """int32[...]: king-move distance from ``pos`` to each cell (the lattice's metric)."""
    return jnp.max(jnp.abs(cells - pos), axis=-1)


class RayCaster:
    """:func:`cast_rays` for a world whose grid is a static base plus a few cells that change
    (items, boxes, robots), without building the grid and gathering every ray cell each step.

    What the base alone shows from every cell and heading (the step along each ray of its
    first non-floor cell, and that cell's code) is tabulated once, in NumPy; so is the step at
    which each ray crosses each offset from the sensor. A step then reads one row of each table
    for the sensor's cell and heading, and one entry per changing cell and ray. A changing cell
    wins over the base at the same step, as writing it into the grid would. Equal to
    :func:`cast_rays` on the grid with the changing cells written in (tests/envs check it).
    """

    def __init__(self, rays, ray_length: float, base: np.ndarray):
        offsets, dist, valid = (np.asarray(a) for a in rays)
        base = np.asarray(base)
        h, w = base.shape
        headings, num_rays, length = valid.shape
        self.ray_length, self.length = ray_length, length
        # the base seen from every cell: [H, W, 8, R, L]
        ys, xs = np.meshgrid(np.arange(h), np.arange(w), indexing="ij")
        cell_y = ys[:, :, None, None, None] + offsets[None, None, ..., 0]
        cell_x = xs[:, :, None, None, None] + offsets[None, None, ..., 1]
        inside = valid[None, None] & (cell_y >= 0) & (cell_y < h) & (cell_x >= 0) & (cell_x < w)
        seen = base[np.clip(cell_y, 0, h - 1), np.clip(cell_x, 0, w - 1)]
        hit = inside & (seen != FREE)
        first = np.where(hit.any(-1), hit.argmax(-1), length)  # [H, W, 8, R]; L: nothing
        code = np.take_along_axis(seen, np.minimum(first, length - 1)[..., None], -1)[..., 0]
        self._static_step = jnp.asarray(first, jnp.int32)
        self._static_code = jnp.asarray(code, jnp.int32)
        # the step at which ray (heading, r) crosses offset (dy, dx), L where it does not
        reach = int(np.abs(offsets).max())
        self.reach = reach
        step = np.full((headings, num_rays, 2 * reach + 1, 2 * reach + 1), length, np.int32)
        for hd in range(headings):
            for r in range(num_rays):
                for k in np.flatnonzero(valid[hd, r])[::-1]:  # the first crossing wins
                    dy, dx = offsets[hd, r, k]
                    step[hd, r, dy + reach, dx + reach] = k
        self._step = jnp.asarray(step)
        # distance at each step, and "missed" past the last one
        self._dist = jnp.asarray(np.concatenate([dist, np.zeros((headings, num_rays, 1))], -1),
                                 jnp.float32)

    def cast(self, pos: jax.Array, heading: jax.Array, cells: jax.Array, codes: jax.Array):
        """``(hit_code int32[R], hit_dist float32[R])`` from cell ``pos`` facing ``heading``,
        with the changing cells ``cells int[N, 2]`` showing ``codes int[N]`` (a negative row
        marks an absent one)."""
        static_step = self._static_step[pos[0], pos[1], heading]  # [R]
        static_code = self._static_code[pos[0], pos[1], heading]
        offset = cells - pos
        near = (cells[:, 0] >= 0) & jnp.all(jnp.abs(offset) <= self.reach, axis=-1)
        index = jnp.clip(offset + self.reach, 0, 2 * self.reach)
        steps = self._step[heading][:, index[:, 0], index[:, 1]]  # [R, N]
        steps = jnp.where(near[None, :], steps, self.length)
        nearest = jnp.argmin(steps, axis=1)  # the first changing cell on each ray
        dynamic_step = jnp.min(steps, axis=1)
        dynamic_first = dynamic_step <= static_step
        step = jnp.where(dynamic_first, dynamic_step, static_step)
        code = jnp.where(dynamic_first, codes[nearest].astype(jnp.int32), static_code)
        missed = step >= self.length
        rows = jnp.arange(step.shape[0])
        hit_dist = jnp.where(missed, 1.0,
                             jnp.minimum(self._dist[heading, rows, step] / self.ray_length, 1.0))
        return jnp.where(missed, 0, code), hit_dist
