"""Factory yard (Forky): the paper's Experiment 3 B, grounded with the same Store institution.

Environment card
----------------
* Agents: ``forky`` (a forklift robot; the Buyer when grounded with the Store institutions).
* World: a 19×15 yard with border walls, a conveyor belt along the top (15 cells), four
  pallet stacks (obstacles), a container hatch in the middle (PayPlace) and a yard gate in the
  bottom wall (ExitPlace). Boxes of three types (box1, box2, box3) ride the belt from left to
  right, one cell every ``belt_every`` (4) steps: they appear at the left end and leave at the
  right end. An episode draws the belt schedule (24 slots cycling through the belt, each
  empty or carrying a random box type with chance ``box_rate``, each type at least once), so
  boxes are sometimes absent, and Forky's start cell and heading.
* Forky is twice as slow as Robby: a move or a turn takes two steps; in the second step
  Forky finishes it and whatever action is chosen does nothing (no behavior is active).
* Behaviors and preconditions (a failed one is not active):

  ============  ===================================================================
  forward       the cell ahead is floor (then busy for a step)
  backward      the cell behind is floor (then busy for a step)
  left, right   always (then busy for a step)
  wait          always
  lift          a box on the belt cell in front and Forky's fork empty
  leave         Forky holds a box and the hatch is within ``transfer_range`` (2); the box
                goes into the container (the hatch is used when Forky is at it)
  open_gate     the gate is the cell in front
  ============  ===================================================================
* State variables: ``active``, ``used`` (lift uses the lifted box's type, leave the hatch
  when at it), ``at`` (Chebyshev distance 1: beside the hatch, in front of the gate, beside a
  belt cell carrying a box of that type), ``near`` (distance <= 2), ``has``.
* Observation: the store's layouts (:mod:`normrl.envs.views`). Standard: 7 (5 + 3) + 4 + 8 +
  2·5 = 78. Abstract: exactly the store's (54 for StoreBasic, 64 for Store), so a policy
  trained in the store runs here unchanged; so do its actions (movement, then one per act).
* Grounding (default): Buyer = forky, GetGoods = lift, Pay = leave, Exit = open_gate,
  Goods = box1, PayPlace = hatch, ExitPlace = gate.
* Episodes: as the store (the world emits frames and truncates at 2000 steps; ``normrl.make``
  wraps it, adding adherence, restart_after_violation and the norm reward).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from normrl.domain import Domain
from normrl.envs import views
from normrl.envs.factory_yard.generator import parse, sample_episode
from normrl.envs.factory_yard.planner import shortest_plan
from normrl.envs.factory_yard.types import (
    AGENT,
    BACKWARD,
    BEHAVIORS,
    BOXES,
    FIXED_OBJECTS,
    FORWARD,
    LEAVE,
    LEFT,
    LIFT,
    MOVEMENT,
    OPEN_GATE,
    RIGHT,
    SLOTS,
    FactoryParams,
    FactoryState,
)
from normrl.envs.lattice import (
    FREE,
    RAY_LENGTH,
    LatticeWorld,
    RayCaster,
    cast_rays,
    chebyshev,
)
from normrl.envs.lattice import default_grounding as lattice_default
from normrl.grounding import Grounding
from normrl.institution.model import Institution
from normrl.envs.factory_yard import viewer

DEFAULT_GROUNDING = {"roles": {"Buyer": [AGENT]},
                     "acts": {"GetGoods": ["lift"], "Pay": ["leave"], "Exit": ["open_gate"]},
                     "arts": {"Goods": ["box1"], "PayPlace": ["hatch"], "ExitPlace": ["gate"]}}


def factory_domain() -> Domain:
    return Domain("factory-yard", (AGENT,), BEHAVIORS, BOXES + FIXED_OBJECTS,
                  {AGENT: frozenset(BEHAVIORS)},
                  {"has": ("agent", "object"), "near": ("agent", "object")})


def default_grounding(institution: Institution) -> Grounding:
    return lattice_default(institution, DEFAULT_GROUNDING)


class FactoryYardEnv(LatticeWorld[FactoryState, FactoryParams]):
    """The factory yard for one institution and view."""

    BEHAVIOR_NAMES, MOVEMENT_BEHAVIORS = BEHAVIORS, MOVEMENT
    DEFAULT_GROUNDING, PARAMS = DEFAULT_GROUNDING, FactoryParams

    name = "FactoryYard"

    def __init__(self, institution: Institution, view: views.View = "standard",
                 observe_at: bool = False):
        self.setup(institution, factory_domain(), view, observe_at, BOXES)
        self.layout, belt = parse()
        objects = self.domain.objects
        self.hatch_obj, self.gate_obj = objects.index("hatch"), objects.index("gate")
        self._base = jnp.asarray(self.layout.base_codes({"H": self.hatch_obj,
                                                         "G": self.gate_obj}))
        self._belt = jnp.asarray(belt)
        self._fixed_cells = jnp.asarray([self.layout.fixed["H"], self.layout.fixed["G"]],
                                        dtype=jnp.int32)
        # the belt is an obstacle where it carries no box: the caster's static part
        belt_base = np.asarray(self._base).copy()
        belt_cells = np.asarray(belt)
        belt_base[belt_cells[:, 0], belt_cells[:, 1]] = 1
        self._caster = RayCaster(self._rays, RAY_LENGTH, belt_base)
        self._ray_hits = jax.jit(lambda state: self.cast_rays(self.codes(state), state.pos,
                                                              state.heading))

    def world_params(self, belt_every: int = 4, box_rate: float = 0.5) -> dict:
        return {"belt_every": jnp.int32(belt_every), "box_rate": jnp.float32(box_rate)}

    # -- the belt -------------------------------------------------------------------------
    def belt_slots(self, shift: jax.Array) -> jax.Array:
        """int32[L]: the schedule slot on each belt cell (upstream first) after ``shift``
        moves of the belt."""
        return (shift - jnp.arange(self._belt.shape[0])) % SLOTS

    def belt_boxes(self, state: FactoryState) -> jax.Array:
        """int32[L]: box type + 1 on each belt cell, 0 for none."""
        slots = self.belt_slots(state.shift)
        return jnp.where(state.lifted[slots], 0, state.schedule[slots])

    def codes(self, state: FactoryState) -> jax.Array:
        boxes = self.belt_boxes(state)
        codes = jnp.where(boxes > 0, boxes + 1, 1).astype(jnp.int8)  # 2 + (type - 1)
        return self._base.at[self._belt[:, 0], self._belt[:, 1]].set(codes)

    def cast_rays(self, codes, pos, heading):
        return cast_rays(self._rays, RAY_LENGTH, codes, pos, heading)

    def navigation_map(self, state: FactoryState) -> tuple[jax.Array, jax.Array]:
        """``(walkable bool[H, W], objects bool[O, H, W])``: where Forky may go and where each
        object is (a box type on every belt cell that carries one; :mod:`normrl.envs.navigation`)."""
        boxes = self.belt_boxes(state)
        kinds = boxes[None, :] == jnp.arange(1, len(BOXES) + 1)[:, None]  # [3, L]
        height, width = self._base.shape
        on_belt = jnp.zeros((len(BOXES), height, width), bool).at[
            :, self._belt[:, 0], self._belt[:, 1]].set(kinds)
        fixed = jnp.zeros((len(FIXED_OBJECTS), height, width), bool).at[
            jnp.arange(len(FIXED_OBJECTS)), self._fixed_cells[:, 0],
            self._fixed_cells[:, 1]].set(True)
        return self._base == FREE, jnp.concatenate([on_belt, fixed])

    def relations(self, state: FactoryState, params: FactoryParams):
        boxes = self.belt_boxes(state)
        belt_distance = chebyshev(self._belt, state.pos)  # [L]
        kinds = boxes[None, :] == jnp.arange(1, len(BOXES) + 1)[:, None]  # [3, L]
        box_distance = jnp.min(jnp.where(kinds, belt_distance[None, :], 1 << 20), axis=1)
        distance = jnp.concatenate([box_distance, chebyshev(self._fixed_cells, state.pos)])
        has = jnp.zeros(len(self.domain.objects), bool).at[state.held].set(
            state.held >= 0, mode="drop")
        return distance <= 1, distance <= params.near_radius, has

    def sensed(self, state: FactoryState):
        boxes = self.belt_boxes(state)
        return jnp.where((boxes > 0)[:, None], self._belt, -1), boxes + 1  # a box shows its type

    def start(self, key: jax.Array, params: FactoryParams) -> FactoryState:
        schedule, pos, heading = sample_episode(key, self.layout, params.box_rate)
        return FactoryState(
            pos=pos, heading=heading, held=jnp.int32(-1), busy=jnp.bool_(False),
            schedule=schedule, lifted=jnp.zeros(SLOTS, bool), shift=jnp.int32(0),
            gate_open=jnp.bool_(False),
            motion=jnp.zeros(2, jnp.int32), executed=jnp.zeros(len(BEHAVIORS), bool),
            last=jnp.int32(-1), t=jnp.int32(0))

    def transition(self, state: FactoryState, behavior: jax.Array, params: FactoryParams):
        direction = self._dirs[state.heading]
        front, back = state.pos + direction, state.pos - direction
        free = lambda cell: self._base[cell[0], cell[1]] == FREE
        boxes = self.belt_boxes(state)
        on_belt = jnp.all(self._belt == front, axis=1) & (boxes > 0)
        possible = jnp.stack([
            free(front), free(back), True, True, True,
            jnp.any(on_belt) & (state.held < 0),
            (state.held >= 0) & (chebyshev(state.pos, self._fixed_cells[0])
                                 <= params.transfer_range),
            jnp.all(front == self._fixed_cells[1])])
        done_b = ~state.busy & (behavior >= 0) & possible[jnp.maximum(behavior, 0)]
        active = jnp.zeros(len(BEHAVIORS), bool).at[behavior].set(done_b, mode="drop")

        pos = jnp.where(active[FORWARD], front, jnp.where(active[BACKWARD], back, state.pos))
        heading = (state.heading + active[RIGHT].astype(jnp.int32)
                   - active[LEFT].astype(jnp.int32)) % 8
        cell = jnp.argmax(on_belt)
        kind = boxes[cell] - 1
        slot = self.belt_slots(state.shift)[cell]
        lifted = state.lifted.at[slot].set(state.lifted[slot] | active[LIFT])
        held = jnp.where(active[LIFT], kind, jnp.where(active[LEAVE], -1, state.held))
        t = state.t + 1
        shift = t // params.belt_every
        # a slot entering the belt brings a fresh box
        entering = shift % SLOTS
        lifted = lifted.at[entering].set(lifted[entering] & (shift == state.shift))
        moves = active[FORWARD] | active[BACKWARD] | active[LEFT] | active[RIGHT]
        nxt = state.replace(pos=pos, heading=heading, held=held.astype(jnp.int32),
                            lifted=lifted, shift=shift.astype(jnp.int32), t=t, busy=moves,
                            gate_open=state.gate_open | active[OPEN_GATE],
                            motion=pos - state.pos, executed=state.executed | active,
                            last=jnp.where(done_b, behavior, -1))

        at, near, has = self.relations(nxt, params)
        used = jnp.zeros((len(BEHAVIORS), len(self.domain.objects)), bool)
        used = used.at[LIFT, kind].set(active[LIFT], mode="drop")
        used = used.at[LEAVE, self.hatch_obj].set(active[LEAVE] & at[self.hatch_obj])
        return nxt, self.one_agent_frame(active, used, at, has, near)

    def shortest_plan(self, env, params, state):
        return shortest_plan(env, params, state)

    def render(self, state, extra: tuple[str, ...] = ()) -> np.ndarray:
        return viewer.render(self, state, extra)
