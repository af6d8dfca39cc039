"""The toy world of the tests: a corridor of cells 0..L-1, a shelf at one end, a till at the
other, and the Store's three norms on it. Its labels are exact by construction, so tests can
compare what a wrapper reports with ``normrl verify`` on what it recorded.

One world, two faces, the same moves (:func:`move`):

* :class:`Corridor`, a plain JAX environment in gymnax's protocol (no normrl base class, the
  5-tuple step), labelled by :func:`labels` (a typed frame), for ``normrl.wrap``;
* :class:`GymCorridor`, a ``gymnasium.Env`` on NumPy (its observation the one-hot cell),
  labelled by :func:`label` (atoms by name), for ``NormWrapper`` and the vector wrapper.

Both label a step the same way: ``take`` is active (and uses the shelf) only at the shelf,
``pay`` anywhere, using the till there; ``at`` the shelf or the till after the move; moves
are not labelled.
"""

from __future__ import annotations

from typing import Any, ClassVar, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from normrl.domain import parse_domain
from normrl.functional import FrameSpec
from normrl.grounding import parse_grounding
from normrl.institution import parse_institution

try:
    from gymnasium import Env as _GymEnv
    from gymnasium import spaces
except ImportError:  # the gym extra is optional: only GymCorridor needs it
    _GymEnv, spaces = object, None

LENGTH = 5
LEFT, RIGHT, TAKE, PAY = range(4)
ACTIONS = ("left", "right", "take", "pay")
SHELF, TILL = 0, LENGTH - 1
PLACES = {SHELF: "shelf", TILL: "till"}

DOMAIN_TEXT = """
domain: corridor
agents: [walker]
behaviors: [left, right, take, pay]
objects: [shelf, till]
can: {walker: [left, right, take, pay]}
classes: {has: [agent, object]}
"""
INSTITUTION_TEXT = """
institution: Shop
roles: [Buyer]
acts: [GetGoods, Pay]
arts: [Goods, PayPlace]
norms:
  - mustUse(Buyer, GetGoods, Goods)
  - mustAt(Buyer, Pay, PayPlace)
  - before((Buyer, GetGoods, Goods), (Buyer, Pay, PayPlace))
"""
GROUNDING_TEXT = """
grounding:
  roles: {Buyer: [walker]}
  acts: {GetGoods: [take], Pay: [pay]}
  arts: {Goods: [shelf], PayPlace: [till]}
"""
DOMAIN = parse_domain(DOMAIN_TEXT)
INSTITUTION = parse_institution(INSTITUTION_TEXT)
GROUNDING = parse_grounding(GROUNDING_TEXT)
SPEC = FrameSpec.of(DOMAIN)


def setting_parts() -> tuple[Any, Any, Any]:
    """The institution, the domain and the grounding, as ``NormWrapper`` takes them."""
    return INSTITUTION, DOMAIN, GROUNDING


def move(x, held, action, xp=np):
    """One step of the world on NumPy or JAX: ``(x, held)`` after ``action``."""
    held = xp.where((action == TAKE) & (x == SHELF), 1.0, held)
    return xp.clip(x + (action == RIGHT) - (action == LEFT), 0, LENGTH - 1), held


class State(NamedTuple):
    x: jax.Array
    held: jax.Array
    t: jax.Array


class Params(NamedTuple):
    max_steps: jax.Array


class Corridor:
    """gymnax-style: ``reset(key, params)``, ``step(...) -> (obs, state, reward, done, info)``."""

    num_actions = len(ACTIONS)
    observation_size = LENGTH + 1

    @property
    def default_params(self):
        return Params(jnp.int32(20))

    def obs(self, state):
        return jnp.concatenate([jax.nn.one_hot(state.x, LENGTH), state.held[None]]).astype(
            jnp.float32)

    def reset(self, key, params):
        state = State(jax.random.randint(key, (), 0, LENGTH), jnp.float32(0), jnp.int32(0))
        return self.obs(state), state

    def step(self, key, state, action, params):
        x, held = move(state.x, state.held, action, jnp)
        state = State(x, held, state.t + 1)
        return self.obs(state), state, jnp.float32(0), state.t >= params.max_steps, {}


def labels(state, action, next_state, info):
    """Typed-frame labels by name (see the module docstring)."""
    took = (action == TAKE) & (state.x == SHELF)
    frame = SPEC.empty()
    frame = frame.set("active", "walker", "take", value=took)
    frame = frame.set("used", "walker", "take", "shelf", value=took)
    frame = frame.set("active", "walker", "pay", value=action == PAY)
    frame = frame.set("used", "walker", "pay", "till", value=(action == PAY) & (state.x == TILL))
    frame = frame.set("at", "walker", "shelf", value=next_state.x == SHELF)
    frame = frame.set("at", "walker", "till", value=next_state.x == TILL)
    return frame.set("has", "walker", "shelf", value=next_state.held > 0)


def dict_labels(state, action, next_state, info):
    """The same labels as a plain mapping of class -> bool array."""
    frame = labels(state, action, next_state, info)
    return {cls: frame[cls] for cls in frame}


def make_corridor(reward: str = "adherence", max_steps: int = 20):
    """A ``module:factory`` for ``normrl train --env tests.corridor:make_corridor``."""
    import normrl

    env = normrl.wrap(Corridor(), INSTITUTION, DOMAIN, GROUNDING, labeling=labels,
                      reward=reward)
    return env, env.make_params(inner=Params(jnp.int32(max_steps)))


class GymCorridor(_GymEnv):
    """The corridor as a ``gymnasium.Env`` on NumPy; the observation is the one-hot cell."""

    metadata: ClassVar[dict[str, Any]] = {"render_modes": []}

    def __init__(self, max_steps: int = 30):
        self.max_steps = max_steps
        self.observation_space = spaces.Box(0.0, 1.0, shape=(LENGTH,), dtype=np.float32)
        self.action_space = spaces.Discrete(len(ACTIONS))
        self.pos, self.held, self.t = 0, 0.0, 0

    def _obs(self) -> np.ndarray:
        return np.eye(LENGTH, dtype=np.float32)[self.pos]

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.pos, self.held, self.t = int(self.np_random.integers(LENGTH)), 0.0, 0
        return self._obs(), {}

    def step(self, action):
        x, held = move(self.pos, self.held, int(action))
        self.pos, self.held, self.t = int(x), float(held), self.t + 1
        return self._obs(), 0.0, False, self.t >= self.max_steps, {"pos": self.pos}


def label(obs: np.ndarray, action: Any, info: dict, env: Any) -> dict:
    """The step's true atoms by name, as :func:`labels` gives them (``has`` left out). Taking
    and paying do not move, so the cell after the step (``obs``) is where they were done."""
    behavior, cell = ACTIONS[int(action)], int(np.argmax(obs))
    atoms: dict[str, list] = {"active": [], "used": []}
    if behavior == "take" and cell == SHELF:
        atoms["active"].append(("walker", "take"))
        atoms["used"].append(("walker", "take", "shelf"))
    elif behavior == "pay":
        atoms["active"].append(("walker", "pay"))
        if cell == TILL:
            atoms["used"].append(("walker", "pay", "till"))
    if cell in PLACES:
        atoms["at"] = [("walker", PLACES[cell])]
    return atoms
