"""Grounding: joining an institution to a domain (docs/semantics.md §3).

```yaml
grounding:
  roles: {Buyer: [robby]}
  acts: {GetGoods: [pick], Pay: [transfer]}
  arts: {Goods: [battery], PayPlace: [register]}
```
A grounding becomes three boolean masks, so changing it changes arrays, not code:
``role[R, A]``, ``act[K, B]`` and ``target[M + R, O]`` (the arts, then the roles: a role in
a triple's third place stands for the objects named like its agents).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np

from normrl._yaml import (Located, expect_mapping, expect_names, load_located, load_located_text,
                          refuse_unknown_keys)
from normrl.domain import Domain
from normrl.errors import GroundingError, did_you_mean, expected_one_of, listed
from normrl.institution.model import Institution, Norm
from normrl.semantics.qualifiers import get_qualifier

PARTS = (("roles", "role", "agent"), ("acts", "act", "behavior"), ("arts", "art", "object"))


class GroundingMasks(NamedTuple):
    """The grounding as data: ``role[R, A]``, ``act[K, B]``, ``target[M + R, O]``."""

    role: np.ndarray
    act: np.ndarray
    target: np.ndarray


@dataclass(frozen=True)
class Grounding:
    """``G_A ⊆ Roles × Agents``, ``G_B ⊆ Acts × Behaviors``, ``G_O ⊆ Arts × Objects``."""

    roles: Mapping[str, tuple[str, ...]]
    acts: Mapping[str, tuple[str, ...]]
    arts: Mapping[str, tuple[str, ...]]
    path: str | None = field(default=None, compare=False)
    # (line, column) of each name, for errors: key ("roles", "Buyer") or ("roles", "Buyer", "robby")
    where: Mapping[tuple[str, ...], tuple[int, int]] = field(default_factory=dict, compare=False)

    @classmethod
    def from_dict(cls, data: Mapping[str, Mapping[str, Sequence[str] | str]]) -> Grounding:
        """From ``{"roles": {...}, "acts": {...}, "arts": {...}}`` (a missing part is empty)."""
        def normal(part: str) -> dict[str, tuple[str, ...]]:
            return {k: (v,) if isinstance(v, str) else tuple(v) for k, v in data.get(part, {}).items()}
        unknown = set(data) - {"roles", "acts", "arts"}
        if unknown:
            raise GroundingError(f"unknown grounding part '{sorted(unknown)[0]}'; expected roles, "
                                 "acts, arts")
        return cls(normal("roles"), normal("acts"), normal("arts"))

    def replace(self, **parts: Mapping[str, Sequence[str] | str]) -> Grounding:
        """A copy with some entries changed, e.g. ``g.replace(arts={"Goods": "drill"})``."""
        merged = {"roles": dict(self.roles), "acts": dict(self.acts), "arts": dict(self.arts)}
        for part, entries in parts.items():
            merged[part].update(entries)
        return Grounding.from_dict(merged)

    def _error(self, message: str, *key: str) -> GroundingError:
        # a missing entry has no position of its own: point at the part, else the section
        for end in range(len(key), -1, -1):
            if tuple(key[:end]) in self.where:
                line, column = self.where[tuple(key[:end])]
                return GroundingError(message, self.path, line, column)
        return GroundingError(message, self.path)

    def masks(self, institution: Institution, domain: Domain) -> GroundingMasks:
        """Check names and admissibility, then build the masks."""
        check_admissible(institution, domain, self)
        agents, behaviors, objects = (_positions(domain.names(kind)) for kind in
                                      ("agent", "behavior", "object"))
        role = np.zeros((len(institution.roles), len(agents)), dtype=bool)
        act = np.zeros((len(institution.acts), len(behaviors)), dtype=bool)
        target = np.zeros((len(institution.targets), len(objects)), dtype=bool)
        for r, name in enumerate(institution.roles):
            for agent in self.roles.get(name, ()):
                role[r, agents[agent]] = True
                if agent in objects:
                    target[len(institution.arts) + r, objects[agent]] = True
        for k, name in enumerate(institution.acts):
            for behavior in self.acts.get(name, ()):
                act[k, behaviors[behavior]] = True
        for m, name in enumerate(institution.arts):
            for obj in self.arts.get(name, ()):
                target[m, objects[obj]] = True
        return GroundingMasks(role, act, target)


def _positions(names: Sequence[str]) -> dict[str, int]:
    return {name: index for index, name in enumerate(names)}


def check_admissible(institution: Institution, domain: Domain, grounding: Grounding) -> None:
    """Raise :class:`GroundingError` unless the grounding is admissible (docs/semantics.md §3)."""
    abstract = {"roles": institution.roles, "acts": institution.acts, "arts": institution.arts}
    for part, kind, concrete_kind in PARTS:
        concrete = domain.names(concrete_kind)
        known, declared = set(abstract[part]), set(concrete)
        for name, values in getattr(grounding, part).items():
            if name not in known:
                raise grounding._error(f"unknown {kind} '{name}'{did_you_mean(name, abstract[part])}"
                                       f" in grounding.{part}; {expected_one_of(abstract[part])}",
                                       part, name)
            for value in values:
                if value not in declared:
                    raise grounding._error(f"unknown {concrete_kind} '{value}' for {kind} '{name}'"
                                           f"{did_you_mean(value, concrete)}; the domain "
                                           f"'{domain.name}' has {listed(concrete)}",
                                           part, name, value)

    checked: set[tuple[str, str]] = set()  # each (role, act) once, however many norms share it
    roles, objects = set(institution.roles), set(domain.objects)
    for norm in institution.norms:
        qualifier = get_qualifier(norm.qualifier)
        for triple in norm.triples:
            agents = grounding.roles.get(triple.role, ())
            if not agents:
                raise grounding._error(f"role '{triple.role}' grounds no agent, but norm {norm} "
                                       "needs it; add it under grounding.roles", "roles")
            behaviors = grounding.acts.get(triple.act, ())
            if not behaviors:
                raise grounding._error(f"act '{triple.act}' grounds no behavior, but norm {norm} "
                                       "needs it; add it under grounding.acts", "acts")
            if (triple.role, triple.act) not in checked:
                for agent in agents:
                    if domain.can.get(agent, frozenset()).isdisjoint(behaviors):
                        can_do = listed(sorted(domain.can.get(agent, ()))) or "nothing"
                        raise grounding._error(
                            f"grounding is not admissible: agent '{agent}' of role "
                            f"'{triple.role}' cannot perform act '{triple.act}', which norm "
                            f"{norm} needs: none of the behaviors grounded to '{triple.act}' "
                            f"({listed(behaviors)}) is in can[{agent}] of the domain ({can_do})",
                            "acts", triple.act)
                checked.add((triple.role, triple.act))
            if qualifier is not None and qualifier.reads_targets:
                if triple.target in roles:
                    grounded = [a for a in grounding.roles.get(triple.target, ()) if a in objects]
                else:
                    grounded = list(grounding.arts.get(triple.target, ()))
                if not grounded:
                    raise grounding._error(_no_object_message(institution, norm, triple.target),
                                           "arts", triple.target)


def _no_object_message(institution: Institution, norm: Norm, target: str) -> str:
    if target in institution.roles:
        return (f"role '{target}' in the third place grounds no object, but norm {norm} reads "
                f"where its act is used or done; list the agents of '{target}' among the "
                "domain's objects")
    return (f"art '{target}' grounds no object, but norm {norm} reads where its act is used "
            "or done; add it under grounding.arts")


def load_grounding(path: str | Path) -> Grounding:
    return grounding_from_node(load_located(path, GroundingError))


def parse_grounding(text: str, path: str = "<string>") -> Grounding:
    return grounding_from_node(load_located_text(text, path, GroundingError))


def grounding_from_node(node: Located) -> Grounding:
    """From a mapping with a ``grounding`` key (a grounding file or a setting file)."""
    mapping = expect_mapping(node, GroundingError, "a grounding file")
    refuse_unknown_keys(mapping, "grounding", GroundingError)
    if "grounding" not in mapping:
        raise node.error(GroundingError, "missing key 'grounding'; expected grounding: "
                                         "{roles: ..., acts: ..., arts: ...}")
    section = expect_mapping(mapping["grounding"][1], GroundingError, "'grounding'")
    parts: dict[str, dict[str, tuple[str, ...]]] = {"roles": {}, "acts": {}, "arts": {}}
    where: dict[tuple[str, ...], tuple[int, int]] = {
        (): (mapping["grounding"][0].line, mapping["grounding"][0].column)}
    for part, (key_node, value) in section.items():
        if part not in parts:
            raise key_node.error(GroundingError, f"unknown key '{part}' in grounding"
                                                 f"{did_you_mean(part, parts)}; expected roles, "
                                                 "acts, arts")
        where[(part,)] = (key_node.line, key_node.column)
        for name, (name_node, names) in expect_mapping(value, GroundingError,
                                                       f"grounding.{part}").items():
            where[(part, name)] = (name_node.line, name_node.column)
            items = expect_names(names, GroundingError, f"grounding.{part}.{name}")
            for item in items:
                if (part, name, item.value) in where:
                    line, _ = where[(part, name, item.value)]
                    raise item.error(GroundingError, f"duplicate '{item.value}' in grounding."
                                                     f"{part}.{name} (first at line {line})")
                where[(part, name, item.value)] = (item.line, item.column)
            parts[part][name] = tuple(item.value for item in items)
    return Grounding(parts["roles"], parts["acts"], parts["arts"], path=node.path, where=where)
