"""An institution or grounding as the environments accept it (an object, a shipped name, a
path, or a grounding's dict) resolved to the object."""

from __future__ import annotations

from pathlib import Path

from normrl.grounding import Grounding, load_grounding
from normrl.institution import Institution, load_institution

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


def resolve_grounding(grounding: Grounding | dict | str | Path | None,
                      default: Grounding) -> Grounding:
    if grounding is None:
        return default
    if isinstance(grounding, Grounding):
        return grounding
    if isinstance(grounding, dict):
        return Grounding.from_dict(grounding)
    return load_grounding(grounding)
