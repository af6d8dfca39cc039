"""``make_market``: ``Market-v0`` as :func:`normrl.envs.make` builds it (the market world of
:mod:`.env` inside the norm wrapper)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from normrl.envs.market.env import ENV_ID
from normrl.envs.registry import make
from normrl.grounding import Grounding
from normrl.institution.model import Institution

InstitutionSpec = str | Path | Institution
GroundingSpec = Grounding | dict | str | Path | None


def make_market(name: str = ENV_ID, *, institution: InstitutionSpec = "market",
                items: int | None = None, view: str = "standard", reward: str = "adherence",
                grounding: GroundingSpec = None, goods: str | Sequence[str] | None = None,
                max_steps: int = 2000,
                extra_institutions: Sequence[InstitutionSpec | tuple[InstitutionSpec,
                                                                     GroundingSpec]] = (),
                observe_at: bool = False, **world: Any):
    """``Market-v0``, with the Market institution by default.

    ``extra_institutions``: institutions monitored on the same trajectory besides the main
    one, each a name, path or :class:`Institution`, or an ``(institution, grounding)`` pair
    (default grounding: the market's, restricted to its names), e.g. ``("courtesy",)``.
    """
    if name.removeprefix("normrl/") != ENV_ID:
        raise ValueError(f"make_market builds {ENV_ID}, not '{name}'")
    return make(ENV_ID, institution=institution, items=items, view=view, reward=reward,
                grounding=grounding, goods=goods, max_steps=max_steps,
                extra_institutions=extra_institutions, observe_at=observe_at, **world)
