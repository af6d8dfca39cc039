"""``make(name, **params) -> (env, params)``: the registered environments.

The registry is a table from id to :class:`EnvEntry` (how to build the world, its default
institution, whether it has an agent axis); ``make`` wraps a world in :func:`normrl.wrap`
with the institution and grounding asked for. :func:`register` adds an id.

========================  ==========================================================
``Store-v0``              the store with 13 item types (paper Experiments 2-5)
``Store3-v0``             the simplified store with 3 items (paper Experiment 1)
``FactoryYard-v0``        Forky in the factory yard (paper Experiment 3 B)
``StoreVaried-v0``        Store-v0 with per-episode variations (slow moves, payment
                          that hands the item over, absent, riding and restocked items,
                          a moved door, a walled shelf band), for sources that must
                          transfer to other domains
``StoreVariedExit-v0``    StoreVaried-v0 whose door moves and whose items are restocked
                          in half the episodes each (the 5-norm transfer source's)
``Market-v0``             Robby the buyer and Kobby the seller (paper Experiment 5; two
                          agents: PettingZoo, ``normrl.adapters.pettingzoo``)
========================  ==========================================================

Parameters (all keyword, all optional):

* ``institution``: ``"store-basic"`` (the default: the 3 norms of Experiments 1-3; Market-v0
  defaults to ``"market"``), ``"store"``
  (5 norms, Experiment 4), a path to an institution YAML file, or an
  :class:`~normrl.institution.Institution`.
* ``items``: 3 or 13 (``Store-v0`` only; ``Store3-v0`` is ``items=3``).
* ``view``: ``"standard"`` (default) or ``"abstract"`` (docs/semantics.md §6).
* ``reward``: a family of :mod:`normrl.rewards` (default ``"adherence"``).
* ``grounding``: a :class:`~normrl.grounding.Grounding`, a ``{"roles":..., "acts":...,
  "arts":...}`` dict or a grounding YAML path (default: the paper's grounding of the domain).
* ``goods``: an object name or a list of them; with a list, every episode draws its Goods
  uniformly from it (randomised grounding, without recompiling).
* ``max_steps`` (2000), ``transfer_range`` (2), ``near_radius`` (2).
* ``observe_at``: end the observation with ``at`` per object or art (default False; it
  changes the observation size, see :mod:`normrl.envs.views`).
* ``extra_institutions``: further institutions monitored on the same trajectory, each a name,
  path or :class:`~normrl.institution.Institution`, or an ``(institution, grounding)`` pair
  (default grounding: the world's, restricted to the institution's names); one norm wrapper
  over all of them (:mod:`normrl.functional.institutions`), e.g. Market-v0 with
  ``("courtesy",)``.
* ``accept_range`` (2, Market-v0 only): how far the seller may stand from a payer it takes
  a payment from.
"""

from __future__ import annotations

import importlib
import inspect
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

from normrl.envs.specs import resolve_grounding, resolve_institution  # noqa: F401 - re-exported
from normrl.errors import NormrlError
from normrl.grounding import Grounding
from normrl.institution import Institution

if TYPE_CHECKING:
    from normrl.functional.base import Environment

@dataclass(frozen=True)
class EnvEntry:
    """One registered id. ``world(institution, items, view, observe_at)`` builds a
    label-emitting world (:class:`normrl.envs.lattice.LatticeWorld`), given ``extras=`` too
    when ``make`` has extra institutions (the further institutions the wrapper monitors, for
    the world's viewer to name); an entry with ``make`` builds the environment and its params
    itself."""

    world: Callable[..., Any] | None
    institution: str = "store-basic"
    multi_agent: bool = False
    make: Callable[..., tuple[Any, Any]] | None = None


def _store(num_items: int | None):
    def world(institution, items, view, observe_at, extras=()):  # its viewer shows the main
        # lazy: keeps import normrl.envs free of JAX (the CLI reads ENV_IDS without it)
        from normrl.envs.store.env import StoreEnv

        if num_items is not None and items not in (None, num_items):
            raise ValueError(f"Store{num_items}-v0 has {num_items} items; use Store-v0 for "
                             f"items={items}")
        return StoreEnv(institution, num_items=num_items or items or 13, view=view,
                        observe_at=observe_at)
    return world


def _factory_yard(institution, items, view, observe_at, extras=()):  # viewer: the main
    # lazy: keeps import normrl.envs free of JAX
    from normrl.envs.factory_yard.env import FactoryYardEnv

    if items is not None:
        raise ValueError("FactoryYard-v0 takes no 'items'")
    return FactoryYardEnv(institution, view=view, observe_at=observe_at)


def _varied_store(name: str, **defaults: float):
    def world(institution, items, view, observe_at, extras=()):  # viewer: the main
        # lazy: keeps import normrl.envs free of JAX
        from normrl.envs.varied_store.env import VariedStoreEnv

        if items not in (None, 13):
            raise ValueError(f"{name} has 13 items")
        return VariedStoreEnv(institution, view=view, observe_at=observe_at,
                              defaults=defaults)
    return world


def _market(institution, items, view, observe_at, extras=()):
    # lazy: keeps import normrl.envs free of JAX
    from normrl.envs.market.env import MarketEnv

    return MarketEnv(institution, num_items=items or 13, view=view, observe_at=observe_at,
                     extras=extras)


REGISTRY: dict[str, EnvEntry] = {
    "Store-v0": EnvEntry(_store(None)),
    "Store3-v0": EnvEntry(_store(3)),
    "FactoryYard-v0": EnvEntry(_factory_yard),
    "StoreVaried-v0": EnvEntry(_varied_store("StoreVaried-v0")),
    # the 5-norm transfer source's store: the way out after paying varies too
    "StoreVariedExit-v0": EnvEntry(_varied_store("StoreVariedExit-v0", door_rate=0.5,
                                                 restock_rate=0.5)),
    "Market-v0": EnvEntry(_market, "market", multi_agent=True),
}
ENV_IDS = tuple(k for k, e in REGISTRY.items() if not e.multi_agent)
# environments with an agent axis (actions int[A], rewards float[A]): PettingZoo, not Gymnasium
MULTI_AGENT_ENV_IDS = tuple(k for k, e in REGISTRY.items() if e.multi_agent)


def register(env_id: str, entry: EnvEntry) -> None:
    """Add ``env_id`` to the registry (``make`` and ``normrl train --env`` then know it)."""
    global ENV_IDS, MULTI_AGENT_ENV_IDS
    if env_id in REGISTRY:
        raise ValueError(f"environment '{env_id}' is already registered")
    REGISTRY[env_id] = entry
    ENV_IDS = tuple(k for k, e in REGISTRY.items() if not e.multi_agent)
    MULTI_AGENT_ENV_IDS = tuple(k for k, e in REGISTRY.items() if e.multi_agent)


@lru_cache(maxsize=64)
def _env(name: str, inst: Institution, items: int | None, view: str,
         observe_at: bool = False, extras: tuple[Institution, ...] = ()) -> Any:
    # environments hold no episode data, so one object per configuration is shared, and with
    # it the functions jitted on it (``env.jit_step``, the planner's expander)
    # lazy: keeps import normrl.envs free of JAX
    from normrl.envs.lattice import default_grounding, world_frame
    from normrl.functional.core import NormEnv

    entry = REGISTRY.get(name)
    if entry is None or entry.world is None:
        raise ValueError(f"unknown environment '{name}'; expected one of {', '.join(ENV_IDS)}")
    world = entry.world(inst, items, view, observe_at, **({"extras": extras} if extras else {}))
    return NormEnv(world, inst, world.domain, world.default_grounding(), world_frame,
                   extras=[(e, default_grounding(e, world.DEFAULT_GROUNDING)) for e in extras])


def make(name: str, *, institution: str | Path | Institution | None = None,
         items: int | None = None, view: str = "standard", reward: str = "adherence",
         grounding: Grounding | dict | str | Path | None = None,
         goods: str | Sequence[str] | None = None, max_steps: int = 2000,
         observe_at: bool = False, extra_institutions: Sequence[Any] = (),
         **world: Any) -> tuple[Environment, Any]:
    """Build a registered environment and its params (see the module docstring); a
    ``module:factory`` name calls ``factory(...)`` with those of these options its signature
    names, and must return ``(env, params)``."""
    name = name.removeprefix("normrl/")
    if ":" in name:
        if extra_institutions:
            world["extra_institutions"] = extra_institutions
        return from_path(name, institution=institution, items=items, view=view, reward=reward,
                         grounding=grounding, goods=goods, max_steps=max_steps,
                         observe_at=observe_at, **world)
    entry = REGISTRY.get(name)
    if entry is not None and entry.make is not None:
        return entry.make(name, institution=institution or entry.institution, items=items,
                          view=view, reward=reward, grounding=grounding, goods=goods,
                          max_steps=max_steps, observe_at=observe_at,
                          extra_institutions=extra_institutions, **world)
    default = entry.institution if entry is not None else "store-basic"
    pairs = [e if isinstance(e, tuple) else (e, None) for e in extra_institutions]
    extras = tuple(resolve_institution(i) for i, _ in pairs)
    env = _env(name, resolve_institution(institution or default), items, view, observe_at,
               extras)
    base = resolve_grounding(grounding, env.default_grounding())
    if goods is None:
        groundings = [base]
    else:
        names = [goods] if isinstance(goods, str) else list(goods)
        groundings = [base.replace(arts={"Goods": g}) for g in names]
    extra_groundings = [None if g is None else resolve_grounding(g, base) for _, g in pairs]
    params = env.make_params(groundings, reward_family=reward, max_steps=max_steps,
                             extra_groundings=extra_groundings or None, **world)
    return env, params


def from_path(path: str, **options: Any) -> tuple[Any, Any]:
    """``(env, params)`` from ``factory(**options)`` of ``module:factory``; the options the
    factory's signature does not name are left out (all of them go to a ``**kwargs``)."""
    module_name, _, attribute = path.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise NormrlError(f"environment '{path}': cannot import module '{module_name}' "
                          f"({exc})") from None
    factory = getattr(module, attribute, None)
    if not callable(factory):
        raise NormrlError(f"environment '{path}': module '{module_name}' has no function "
                          f"'{attribute}'")
    parameters = inspect.signature(factory).parameters
    if not any(p.kind == p.VAR_KEYWORD for p in parameters.values()):
        options = {k: v for k, v in options.items() if k in parameters}
    made = factory(**options)
    if not (isinstance(made, tuple) and len(made) == 2):
        raise NormrlError(f"environment '{path}': the factory returned "
                          f"{type(made).__name__}; expected (env, params)")
    return made
