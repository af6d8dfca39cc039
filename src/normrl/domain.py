"""The concrete layer: agents, behaviors, objects, affordances and state-variable classes.

```yaml
domain: store-3
agents: [robby]
behaviors: [forward, backward, left, right, pick, transfer, open_door]
objects: [battery, drill, ax, register, door]
can: {robby: [forward, backward, left, right, pick, transfer, open_door]}
classes: {has: [agent, object]}      # optional: classes beyond active, used, at
```
A frame (one step of a trajectory) is a mapping from class name to a boolean array
whose axes follow the class signature, e.g. ``used[A, B, O]``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from normrl._yaml import (Located, expect_mapping, expect_names, load_located, load_located_text,
                          nested_section, refuse_unknown_keys)
from normrl.errors import DomainError, did_you_mean, expected_one_of

ENTITY_KINDS = ("agent", "behavior", "object")
BUILTIN_CLASSES: dict[str, tuple[str, ...]] = {
    "active": ("agent", "behavior"),
    "used": ("agent", "behavior", "object"),
    "at": ("agent", "object"),
}
REQUIRED_KEYS = ("domain", "agents", "behaviors", "objects", "can")


@dataclass(frozen=True)
class Domain:
    name: str
    agents: tuple[str, ...]
    behaviors: tuple[str, ...]
    objects: tuple[str, ...]
    can: Mapping[str, frozenset[str]]
    classes: Mapping[str, tuple[str, ...]] = field(default_factory=lambda: dict(BUILTIN_CLASSES))
    path: str | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        classes = dict(BUILTIN_CLASSES)
        classes.update(self.classes)
        object.__setattr__(self, "classes", classes)

    def names(self, kind: str) -> tuple[str, ...]:
        return {"agent": self.agents, "behavior": self.behaviors, "object": self.objects}[kind]

    def shape(self, cls: str) -> tuple[int, ...]:
        return tuple(len(self.names(kind)) for kind in self.classes[cls])

    def empty_frame(self) -> dict[str, np.ndarray]:
        """All state variables false."""
        return {cls: np.zeros(self.shape(cls), dtype=bool) for cls in self.classes}

    def can_matrix(self) -> np.ndarray:
        """bool[A, B]: the affordance table ``can``."""
        matrix = np.zeros((len(self.agents), len(self.behaviors)), dtype=bool)
        behaviors = {name: index for index, name in enumerate(self.behaviors)}
        for a, agent in enumerate(self.agents):
            for behavior in self.can.get(agent, ()):
                matrix[a, behaviors[behavior]] = True
        return matrix


def load_domain(path: str | Path) -> Domain:
    return domain_from_node(load_located(path, DomainError))


def parse_domain(text: str, path: str = "<string>") -> Domain:
    return domain_from_node(load_located_text(text, path, DomainError))


def domain_from_node(node: Located) -> Domain:
    mapping = expect_mapping(node, DomainError, "a domain")
    nested = nested_section(node, "domain")
    if nested is not None:
        return domain_from_node(nested)
    refuse_unknown_keys(mapping, "domain", DomainError)
    for required in REQUIRED_KEYS:
        if required not in mapping:
            raise node.error(DomainError, f"missing key '{required}' in the domain; a domain "
                                          f"needs {', '.join(REQUIRED_KEYS)}")
    if not isinstance(mapping["domain"][1].value, str):
        raise mapping["domain"][1].error(DomainError, "expected the domain's name")

    declared: dict[str, tuple[str, ...]] = {}
    for kind in ENTITY_KINDS:
        seen: dict[str, Located] = {}
        for item in expect_names(mapping[kind + "s"][1], DomainError, kind + "s"):
            if item.value in seen:
                raise item.error(DomainError, f"duplicate {kind} '{item.value}' (first at line "
                                              f"{seen[item.value].line})")
            seen[item.value] = item
        declared[kind] = tuple(seen)
    overlap = set(declared["agent"]) & set(declared["behavior"])
    if overlap:
        raise mapping["behaviors"][1].error(DomainError, f"'{sorted(overlap)[0]}' is both an agent "
                                                         "and a behavior")

    can: dict[str, frozenset[str]] = {}
    can_node = mapping["can"][1]
    agents, behaviors = set(declared["agent"]), set(declared["behavior"])
    for agent, (key_node, value) in expect_mapping(can_node, DomainError, "'can'").items():
        if agent not in agents:
            raise key_node.error(DomainError, f"unknown agent '{agent}' in 'can'"
                                              f"{did_you_mean(agent, declared['agent'])}; "
                                              f"{expected_one_of(declared['agent'])}")
        can[agent] = _affordances(agent, value, declared["behavior"], behaviors)

    classes = _classes(mapping["classes"][1]) if "classes" in mapping else dict(BUILTIN_CLASSES)
    return Domain(mapping["domain"][1].value, declared["agent"], declared["behavior"],
                  declared["object"], can, classes, path=node.path)


def _affordances(agent: str, node: Located, behaviors: tuple[str, ...],
                 declared: set[str]) -> frozenset[str]:
    seen: dict[str, Located] = {}
    for item in expect_names(node, DomainError, f"can[{agent}]"):
        if item.value not in declared:
            raise item.error(DomainError, f"unknown behavior '{item.value}' for agent '{agent}'"
                                          f"{did_you_mean(item.value, behaviors)}; "
                                          f"{expected_one_of(behaviors)}")
        if item.value in seen:
            raise item.error(DomainError, f"duplicate behavior '{item.value}' in can[{agent}] "
                                          f"(first at line {seen[item.value].line}, column "
                                          f"{seen[item.value].column})")
        seen[item.value] = item
    return frozenset(seen)


def _classes(node: Located) -> dict[str, tuple[str, ...]]:
    """The built-in classes plus those declared under ``classes``."""
    classes = dict(BUILTIN_CLASSES)
    for cls, (key_node, value) in expect_mapping(node, DomainError, "'classes'").items():
        if cls in BUILTIN_CLASSES:
            raise key_node.error(DomainError, f"'{cls}' is a built-in class and cannot be "
                                              "redeclared")
        # class names are the keys of trajectory lines, so they follow the other names' rules
        expect_names(key_node, DomainError, "'classes'")
        kinds = []
        for item in expect_names(value, DomainError, f"classes[{cls}]"):
            if item.value not in ENTITY_KINDS:
                raise item.error(DomainError, f"unknown entity kind '{item.value}' in class "
                                              f"'{cls}'{did_you_mean(item.value, ENTITY_KINDS)}; "
                                              f"{expected_one_of(ENTITY_KINDS)}")
            kinds.append(item.value)
        if not kinds:
            raise value.error(DomainError, f"class '{cls}' needs at least one entity kind; "
                                           f"{expected_one_of(ENTITY_KINDS)}")
        classes[cls] = tuple(kinds)
    return classes
