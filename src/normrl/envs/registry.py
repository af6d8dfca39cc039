"""``make(name, **params) -> (env, params)``: the registered environments.

========================  ==========================================================
``Store-v0``              the store with 13 item types (paper Experiments 2-5)
``Store3-v0``             the simplified store with 3 items (paper Experiment 1)
``FactoryYard-v0``        Forky in the factory yard (paper Experiment 3 B)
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
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

from normrl.grounding import Grounding, load_grounding
from normrl.institution import Institution, load_institution

if TYPE_CHECKING:
    from normrl.envs.base import Environment

ENV_IDS = ("Store-v0", "Store3-v0", "FactoryYard-v0")
# environments with an agent axis (actions int[A], rewards float[A]): PettingZoo, not Gymnasium
MULTI_AGENT_ENV_IDS = ("Market-v0",)
# shipped inside the package (the repository's top-level institutions/ links here)
_INSTITUTIONS = Path(__file__).resolve().parents[1] / "institutions"


def resolve_institution(institution: str | Path | Institution) -> Institution:
    if isinstance(institution, Institution):
        return institution
    path = Path(institution)
    if not path.suffix:
        path = _INSTITUTIONS / f"{institution}.yaml"
    if not path.exists():
        raise FileNotFoundError(f"no institution file {path}; give a path or one of "
                                "'store-basic', 'store'")
    return load_institution(path)


def _grounding(grounding: Grounding | dict | str | Path | None,
               default: Grounding) -> Grounding:
    if grounding is None:
        return default
    if isinstance(grounding, Grounding):
        return grounding
    if isinstance(grounding, dict):
        return Grounding.from_dict(grounding)
    return load_grounding(grounding)


@lru_cache(maxsize=64)
def _env(name: str, inst: Institution, items: int | None, view: str,
         observe_at: bool = False) -> Any:
    # environments hold no episode data, so one object per configuration is shared, and with
    # it the functions jitted on it (``env.jit_step``, the planner's expander)
    if name in ("Store-v0", "Store3-v0"):
        from normrl.envs.store.env import StoreEnv
        if name == "Store3-v0" and items not in (None, 3):
            raise ValueError("Store3-v0 has 3 items; use Store-v0 for items=13")
        return StoreEnv(inst, num_items=3 if name == "Store3-v0" else (items or 13),
                        view=view, observe_at=observe_at)  # type: ignore[arg-type]
    if name == "FactoryYard-v0":
        from normrl.envs.factory_yard.env import FactoryYardEnv
        if items is not None:
            raise ValueError("FactoryYard-v0 takes no 'items'")
        return FactoryYardEnv(inst, view=view, observe_at=observe_at)  # type: ignore[arg-type]
    raise ValueError(f"unknown environment '{name}'; expected one of {', '.join(ENV_IDS)}")


def make(name: str, *, institution: str | Path | Institution | None = None,
         items: int | None = None, view: str = "standard", reward: str = "adherence",
         grounding: Grounding | dict | str | Path | None = None,
         goods: str | Sequence[str] | None = None, max_steps: int = 2000,
         observe_at: bool = False, **world: Any) -> tuple[Environment, Any]:
    """Build a registered environment and its params (see the module docstring)."""
    name = name.removeprefix("normrl/")
    if name in MULTI_AGENT_ENV_IDS:
        from normrl.envs.market.env import make_market

        return make_market(name, institution=institution or "market", items=items, view=view,
                           reward=reward, grounding=grounding, goods=goods,
                           max_steps=max_steps, observe_at=observe_at, **world)
    env = _env(name, resolve_institution(institution or "store-basic"), items, view, observe_at)
    base = _grounding(grounding, env.default_grounding())
    if goods is None:
        groundings = [base]
    else:
        names = [goods] if isinstance(goods, str) else list(goods)
        groundings = [base.replace(arts={"Goods": g}) for g in names]
    params = env.make_params(groundings, reward_family=reward, max_steps=max_steps, **world)
    return env, params
