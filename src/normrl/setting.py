"""A setting: one institution, one domain and one grounding, from one or several files.

Each file may hold any of the three, flat (``institution: Store``, ``roles: ...``) or as
nested sections (``institution: {name: ..., ...}``); together the files must give exactly
one of each.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

from normrl._yaml import SECTION_KEYS, Located, load_located
from normrl.domain import Domain, domain_from_node, load_domain
from normrl.errors import (DomainError, GroundingError, NormrlError, SpecError, did_you_mean,
                           expected_one_of)
from normrl.grounding import Grounding, GroundingMasks, grounding_from_node, load_grounding
from normrl.institution.loader import institution_from_node, load_institution
from normrl.institution.model import Institution

_MARKERS = {"institution": ("institution", "norms"), "domain": ("domain", "agents"),
            "grounding": ("grounding",)}
_ERRORS = {"institution": SpecError, "domain": DomainError, "grounding": GroundingError}


@dataclass(frozen=True)
class Setting:
    institution: Institution
    domain: Domain
    grounding: Grounding

    @cached_property
    def masks(self) -> GroundingMasks:
        return self.grounding.masks(self.institution, self.domain)

    def regrounded(self, grounding: Grounding) -> Setting:
        return Setting(self.institution, self.domain, grounding)


def _sections(node: Located) -> set[str]:
    if not isinstance(node.value, dict):
        return set()
    keys = set(node.value)
    return {section for section, markers in _MARKERS.items() if keys & set(markers)}


def _refuse_unknown_keys(node: Located) -> None:
    """A key of no section is refused here, where the suggestions can cover all three (a
    misspelt 'grounding' would otherwise read as a missing grounding)."""
    if not isinstance(node.value, dict):
        return
    # the error of the file's first section, as its own loader would raise it
    cls = next((_ERRORS[section] for section in _MARKERS if section in _sections(node)),
               NormrlError)
    known = [key for keys in SECTION_KEYS.values() for key in keys]
    for key, (key_node, _) in node.value.items():
        if key not in known:
            raise key_node.error(cls, f"unknown key '{key}'{did_you_mean(key, known)}; "
                                      f"{expected_one_of(known)}")


def load_setting(*paths: str | Path) -> Setting:
    """Read the institution, domain and grounding from the given YAML files, and check that
    the grounding is admissible (a :class:`GroundingError` otherwise)."""
    found: dict[str, Located] = {}
    for path in paths:
        node = load_located(path)
        _refuse_unknown_keys(node)
        sections = _sections(node)
        if not sections:
            raise NormrlError("expected an institution, a domain or a grounding (keys "
                              "'institution', 'domain' or 'grounding')", str(path), 1, 1)
        for section in sections:
            if section in found:
                raise NormrlError(f"a second {section}: the first is in {found[section].path}",
                                  str(path), 1, 1)
            found[section] = node
    for section in _MARKERS:
        if section not in found:
            if len(paths) == 1:
                raise NormrlError(f"no {section} in this file; a setting file holds an "
                                  "institution, a domain and a grounding", str(paths[0]), 1, 1)
            raise NormrlError(f"no {section} among {', '.join(map(str, paths))}; expected an "
                              "institution, a domain and a grounding, in one file or several")
    setting = Setting(institution_from_node(found["institution"]),
                      domain_from_node(found["domain"]), grounding_from_node(found["grounding"]))
    setting.masks  # noqa: B018 - an inadmissible grounding is refused here, at load time
    return setting


def resolve_setting(*parts: Any) -> Setting:
    """A Setting from a Setting, file paths (any split), or institution, domain, grounding
    (each an object or its file's path; the grounding may be a dict)."""
    path_like = (str, os.PathLike)
    if len(parts) == 1 and isinstance(parts[0], Setting):
        return parts[0]
    if parts and all(isinstance(p, path_like) for p in parts):
        return load_setting(*parts)
    if len(parts) != 3:
        raise TypeError("expected a Setting, the paths of setting files, or an institution, a "
                        f"domain and a grounding (objects or paths); got {len(parts)} arguments")
    institution, domain, grounding = parts
    if isinstance(institution, path_like):
        institution = load_institution(institution)
    if isinstance(domain, path_like):
        domain = load_domain(domain)
    if isinstance(grounding, path_like):
        grounding = load_grounding(grounding)
    elif isinstance(grounding, Mapping):
        grounding = Grounding.from_dict(grounding)
    for value, kind in ((institution, Institution), (domain, Domain), (grounding, Grounding)):
        if not isinstance(value, kind):
            raise TypeError(f"expected a {kind.__name__} or its file's path, got "
                            f"{type(value).__name__}")
    return Setting(institution, domain, grounding)
