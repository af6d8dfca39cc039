"""Market (Robby and Kobby): the store with a second robot, the seller.

Environment card
----------------
* Agents: ``robby`` (the Buyer) and ``kobby`` (the Seller), in this order on every agent axis.
* World: the store's layouts (``num_items`` 3 or 13, :mod:`normrl.envs.store.generator`);
  each episode draws the items' shelf cells and two distinct start cells and headings.
* Actions are simultaneous: ``step`` takes ``int[2]``, one action per robot, and the frame is
  read after both have acted.
* Behaviors: the store's eight (Robby can do them all) plus ``accept`` and ``decline``
  (Kobby: forward, backward, left, right, wait, accept, decline), and ``bump``, which no
  robot chooses: it is active when a robot's forward or backward is blocked by the other
  robot (it ``uses`` the robot it ran into). Preconditions as in the store, and:

  ============  ===================================================================
  forward,      also blocked by the other robot: the target cell may be neither where
  backward      the other robot stands at the start of the step nor where it moves to
  accept,       a payment within range: another robot's ``transfer`` is active in this
  decline       same step and it is within ``accept_range`` (2, Chebyshev) of Kobby
  ============  ===================================================================
  So Kobby cannot accept a payment that is not being made: a pay without an accept in the
  same step leaves the payment unmatched, which ``equals`` turns into a violation.
* State variables: ``active[2, 11]``, ``used[2, 11, O]`` (pick uses the item; transfer and
  accept use the register when the robot is at it), ``at``/``near``/``has[2, O]``; the
  objects are the items, register, door, robby and kobby (a robot is never at itself).
* Observations ``float32[2, D]``: each robot's own 7-ray sensor (the other robot is a tag of
  its own in the standard view, an obstacle in the abstract one) and own state, laid out by
  :mod:`normrl.envs.views`. Standard actions: each robot's own behaviors (8 and 7, padded to 8;
  ``valid_actions`` marks the real ones); abstract: movement + one per act (8 each; an act
  that grounds no behavior of the robot does nothing).
* The world emits the frame of each step (``info["frame"]``) and truncates at ``max_steps``;
  ``normrl.make("Market-v0")`` wraps it (:func:`normrl.wrap`), so the rewards are
  ``float32[2]`` from :func:`normrl.rewards.norm_reward`: the adherence reward to every robot
  grounded to a role, each norm's shaping to the robots of its roles.
* Institution: ``institutions/market.yaml`` (store-basic + Seller, ReceivePayment,
  ``mustAt(Seller, ReceivePayment, PayPlace)``, ``equals(Pay, ReceivePayment)``), plus any
  extra institutions on the same trajectory (``extra_institutions=("courtesy",)``, one
  wrapper over several institutions: :mod:`normrl.functional.institutions`).
"""

from __future__ import annotations

from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np

from normrl.domain import Domain
from normrl.envs import views
from normrl.envs.lattice import (
    RAY_LENGTH,
    LatticeWorld,
    RayCaster,
    absent_to_outside,
    cast_rays,
    chebyshev,
)
from normrl.envs.market import viewer
from normrl.envs.market.generator import LAYOUTS, Layout, sample_market
from normrl.envs.market.types import (
    ACCEPT,
    AGENTS,
    BACKWARD,
    BEHAVIORS,
    BUMP,
    CAN,
    DECLINE,
    FIXED_OBJECTS,
    FORWARD,
    INVOLUNTARY,
    KOBBY,
    LEFT,
    MOVEMENT,
    OPEN_DOOR,
    PICK,
    RIGHT,
    ROBBY,
    TRANSFER,
    MarketParams,
    MarketState,
)
from normrl.envs.store.generator import FREE
from normrl.envs.store.types import ITEMS_13
from normrl.institution.model import Institution

ENV_ID = "Market-v0"
# also the Courtesy institution's (Customer, Staff, Bump): a default is restricted to the names
# of the institution it grounds, so one table serves every institution shipped for the market
DEFAULT_GROUNDING = {"roles": {"Buyer": [AGENTS[ROBBY]], "Seller": [AGENTS[KOBBY]],
                               "Customer": [AGENTS[ROBBY]], "Staff": [AGENTS[KOBBY]]},
                     "acts": {"GetGoods": ["pick"], "Pay": ["transfer"],
                              "ReceivePayment": ["accept"], "Exit": ["open_door"],
                              "Bump": ["bump"]},
                     "arts": {"Goods": ["battery"], "PayPlace": ["register"],
                              "ExitPlace": ["door"]}}


def market_domain(num_items: int) -> Domain:
    return Domain(f"market-{num_items}", AGENTS, BEHAVIORS, ITEMS_13[:num_items] + FIXED_OBJECTS,
                  {a: frozenset(CAN[a]) for a in AGENTS},
                  {"has": ("agent", "object"), "near": ("agent", "object")})


class MarketEnv(LatticeWorld[MarketState, MarketParams]):
    """The market world for one institution, size and view (these fix the array shapes);
    ``extras`` are the further institutions the wrapper monitors, named by the viewer."""

    num_agents = len(AGENTS)
    agents = AGENTS
    BEHAVIOR_NAMES, MOVEMENT_BEHAVIORS = BEHAVIORS, MOVEMENT
    DEFAULT_GROUNDING, PARAMS, AGENT_AXIS = DEFAULT_GROUNDING, MarketParams, True

    def __init__(self, institution: Institution, num_items: int = 13,
                 view: views.View = "standard", observe_at: bool = False,
                 extras: Sequence[Institution] = ()):
        if num_items not in LAYOUTS:
            raise ValueError(f"num_items must be one of {sorted(LAYOUTS)}, not {num_items}")
        self.name, self.num_items = f"Market{num_items}", num_items
        self.extras: tuple[Institution, ...] = tuple(extras)
        self.setup(institution, market_domain(num_items), view, observe_at, ITEMS_13)
        self.layout = Layout.parse(LAYOUTS[num_items])
        objects = self.domain.objects
        self.register_obj, self.door_obj = objects.index("register"), objects.index("door")
        self._robot_obj = jnp.asarray([objects.index(a) for a in AGENTS], jnp.int32)
        self._base = jnp.asarray(self.layout.base_codes({"R": self.register_obj,
                                                         "D": self.door_obj}))
        self._fixed_cells = jnp.asarray([self.layout.fixed["R"], self.layout.fixed["D"]],
                                        dtype=jnp.int32)
        # standard view: each robot's own behaviors, padded with "does nothing" (-1); a bump
        # is what happens to a move, not something a robot can choose
        can = self.domain.can_matrix()
        chosen = can & ~np.isin(np.arange(len(BEHAVIORS)), INVOLUNTARY)
        own = [np.flatnonzero(row) for row in chosen]
        table = np.full((len(AGENTS), max(map(len, own))), -1, np.int32)
        for a, behaviors in enumerate(own):
            table[a, : len(behaviors)] = behaviors
        self._standard_table = jnp.asarray(table)
        self._holds_items = jnp.arange(len(AGENTS)) == ROBBY  # the state has one ``held``
        self._caster = RayCaster(self._rays, RAY_LENGTH, np.asarray(self._base))
        self._changing_codes = jnp.concatenate([2 + jnp.arange(num_items, dtype=jnp.int32),
                                                (2 + self._robot_obj).astype(jnp.int32)])
        self._ray_hits = jax.jit(lambda cells, pos, heading: jax.vmap(
            self.cast_rays, (None, 0, 0))(self.codes(cells, pos), pos, heading))

    # -- sizes and names ------------------------------------------------------------------
    @property
    def num_actions(self) -> int:
        """Actions per robot (the larger robot's count; see :attr:`valid_actions`)."""
        if self.view == "standard":
            return int(self._standard_table.shape[1])
        return super().num_actions

    @property
    def valid_actions(self) -> np.ndarray:
        """bool[A, num_actions]: the actions each robot really has (padding is False)."""
        if self.view == "standard":
            return np.asarray(self._standard_table) >= 0
        return np.ones((self.num_agents, self.num_actions), bool)

    @property
    def agent_action_names(self) -> tuple[tuple[str, ...], ...]:
        if self.view == "standard":
            return tuple(tuple(BEHAVIORS[b] for b in row if b >= 0)
                         for row in np.asarray(self._standard_table))
        names = views.action_names(self.view, BEHAVIORS, MOVEMENT, self.institution.acts)
        return (names,) * self.num_agents

    @property
    def action_names(self) -> tuple[str, ...]:
        return self.agent_action_names[ROBBY]

    def world_params(self, accept_range: int = 2) -> dict:
        return {"accept_range": jnp.int32(accept_range)}

    def render(self, state, extra: tuple[str, ...] = ()) -> np.ndarray:
        """uint8[H, W, 3] picture of an unbatched (wrapped) state (:mod:`.viewer`)."""
        return viewer.render(self, state, extra)

    # -- the world ------------------------------------------------------------------------
    def codes(self, item_cell: jax.Array, pos: jax.Array) -> jax.Array:
        """int8[H, W]: the store's codes with the items and both robots placed."""
        items = 2 + jnp.arange(self.num_items, dtype=jnp.int8)
        cells = absent_to_outside(item_cell, self._base.shape)
        codes = self._base.at[cells[:, 0], cells[:, 1]].set(items, mode="drop")
        return codes.at[pos[:, 0], pos[:, 1]].set((2 + self._robot_obj).astype(jnp.int8))

    def sensed(self, state: MarketState):
        """What :meth:`codes` writes into the base (the robots last, so they show where they
        stand), for :class:`RayCaster`."""
        return jnp.concatenate([state.item_cell, state.pos]), self._changing_codes

    def cast_rays(self, codes: jax.Array, pos: jax.Array, heading: jax.Array):
        return cast_rays(self._rays, RAY_LENGTH, codes, pos, heading)

    def ray_hits(self, state: MarketState):
        """``(hit_code int32[A, R], hit_dist float32[A, R])``, jitted (the viewer's rays)."""
        return self._ray_hits(state.item_cell, state.pos, state.heading)

    def relations(self, state: MarketState, params: MarketParams):
        """``(at, near, has)`` bool[A, O]."""
        cells = jnp.concatenate([state.item_cell, self._fixed_cells, state.pos])
        present = (cells[:, 0] >= 0)[None, :]
        present = present & (jnp.arange(cells.shape[0])[None, :] != self._robot_obj[:, None])
        distance = chebyshev(cells[None, :, :], state.pos[:, None, :])
        has = jnp.zeros((self.num_agents, cells.shape[0]), bool).at[ROBBY, state.held].set(
            state.held >= 0, mode="drop")
        return (present & (distance <= 1), present & (distance <= params.near_radius), has)

    def action_table(self, masks) -> jax.Array:
        """int32[A, num_actions]: the behavior each robot's action performs (-1 nothing)."""
        if self.view == "standard":
            return self._standard_table
        return jax.vmap(lambda can: views.action_behaviors(self.view, masks, can, MOVEMENT))(
            self._can)

    def behavior(self, action: jax.Array, params: MarketParams) -> jax.Array:
        """int32[A]: the behavior each robot's action performs (-1: none)."""
        return self.action_table(params.masks)[jnp.arange(self.num_agents), action]

    def start(self, key: jax.Array, params: MarketParams) -> MarketState:
        item_cell, pos, heading = sample_market(key, self.layout, self.num_items)
        a, b = self.num_agents, len(BEHAVIORS)
        return MarketState(
            pos=pos, heading=heading, item_cell=item_cell, held=jnp.int32(-1),
            door_open=jnp.bool_(False), motion=jnp.zeros((a, 2), jnp.int32),
            executed=jnp.zeros((a, b), bool), last=jnp.full(a, -1, jnp.int32), t=jnp.int32(0))

    def _possible(self, state: MarketState, params: MarketParams, behavior: jax.Array):
        """``(possible bool[A, B], front, back, item_in_front, bumped bool[A, A])``: the
        preconditions of the chosen behaviors (accept and decline still False: they wait for
        the transfers; bump False: it is ``bumped``, robot a's move blocked by robot c)."""
        direction = self._dirs[state.heading]
        front, back = state.pos + direction, state.pos - direction
        free = lambda cells: self._base[cells[:, 0], cells[:, 1]] == FREE
        target = jnp.where((behavior == FORWARD)[:, None], front,
                           jnp.where((behavior == BACKWARD)[:, None], back, state.pos))
        other = ~jnp.eye(self.num_agents, dtype=bool)
        same = lambda x, y: jnp.all(x[:, None, :] == y[None, :, :], axis=-1) & other
        # conservative, order-free collision rule: no robot moves into a cell another robot
        # holds or enters in the same step (so two robots never share or swap cells)
        by_robot = same(target, state.pos) | same(target, target)  # [A, A]
        blocked = jnp.any(by_robot, axis=1)
        # a bump: a move into a free cell that only another robot keeps it from (a move into a
        # wall two robots both aim at is no bump)
        moving = (behavior == FORWARD) | (behavior == BACKWARD)
        bumped = by_robot & (moving & free(target) & self._can[:, BUMP])[:, None]
        item_in_front = jnp.all(state.item_cell[None] == front[:, None], axis=-1)  # [A, I]
        near_register = chebyshev(state.pos, self._fixed_cells[0]) <= params.transfer_range
        none = jnp.zeros(self.num_agents, bool)
        always = ~none
        possible = jnp.stack([
            free(front) & ~blocked, free(back) & ~blocked, always, always, always,
            jnp.any(item_in_front, axis=1) & (state.held < 0) & self._holds_items,
            near_register, jnp.all(front == self._fixed_cells[1], axis=-1), none, none, none],
            axis=1)
        return possible & self._can, front, back, item_in_front, bumped

    def transition(self, state: MarketState, behavior: jax.Array, params: MarketParams):
        possible, front, back, item_in_front, bumped = self._possible(state, params, behavior)
        chosen = jax.nn.one_hot(behavior, len(BEHAVIORS), dtype=bool)  # -1 -> all False
        active = chosen & possible
        # a payment can be taken only while it is made: a second pass once transfers are known
        paying = active[:, TRANSFER]
        close = chebyshev(state.pos[:, None, :], state.pos[None, :, :]) <= params.accept_range
        payer = jnp.any(close & paying[None, :] & ~jnp.eye(self.num_agents, dtype=bool), axis=1)
        takes = payer & self._can[:, ACCEPT]
        active = active.at[:, ACCEPT].set(chosen[:, ACCEPT] & takes)
        active = active.at[:, DECLINE].set(chosen[:, DECLINE] & takes)
        done_b = jnp.any(active, axis=1)  # before the bump: a bumped move was not done
        bumps = jnp.any(bumped, axis=1)
        active = active.at[:, BUMP].set(bumps)

        pos = jnp.where(active[:, FORWARD, None], front,
                        jnp.where(active[:, BACKWARD, None], back, state.pos))
        heading = (state.heading + active[:, RIGHT].astype(jnp.int32)
                   - active[:, LEFT].astype(jnp.int32)) % 8
        picks = active[ROBBY, PICK]
        picked = jnp.argmax(item_in_front[ROBBY])
        taken = picks & (jnp.arange(self.num_items) == picked)
        item_cell = jnp.where(taken[:, None], -1, state.item_cell)
        held = jnp.where(picks, picked, state.held).astype(jnp.int32)
        nxt = MarketState(
            pos=pos, heading=heading, item_cell=item_cell, held=held,
            door_open=state.door_open | active[ROBBY, OPEN_DOOR], motion=pos - state.pos,
            executed=state.executed | active,
            last=jnp.where(bumps, BUMP, jnp.where(done_b, behavior, -1)), t=state.t + 1)

        at, near, has = self.relations(nxt, params)
        used = jnp.zeros(active.shape + (len(self.domain.objects),), bool)
        used = used.at[ROBBY, PICK, picked].set(picks)
        register = self.register_obj
        used = used.at[:, TRANSFER, register].set(active[:, TRANSFER] & at[:, register])
        used = used.at[:, ACCEPT, register].set(active[:, ACCEPT] & at[:, register])
        used = used.at[:, BUMP, self._robot_obj].set(bumped)  # whom each robot ran into
        return nxt, {"active": active, "used": used, "at": at, "has": has, "near": near}
