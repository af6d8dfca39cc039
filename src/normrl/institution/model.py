"""The abstract layer: roles, acts, arts and norms (the paper's Definition of an institution)."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class Triple:
    """``(role, act, art)``; the third part may also be a role (``Roles × Acts × (Arts ∪ Roles)``)."""

    role: str
    act: str
    target: str

    def __str__(self) -> str:
        return f"({self.role}, {self.act}, {self.target})"


@dataclass(frozen=True)
class Norm:
    """A qualifier applied to one or more triples, e.g. ``before((B, Get, G), (B, Pay, P))``."""

    qualifier: str
    triples: tuple[Triple, ...]
    line: int | None = field(default=None, compare=False)
    column: int | None = field(default=None, compare=False)

    def __str__(self) -> str:
        if len(self.triples) == 1:
            t = self.triples[0]
            return f"{self.qualifier}({t.role}, {t.act}, {t.target})"
        return f"{self.qualifier}({', '.join(str(t) for t in self.triples)})"

    @property
    def roles(self) -> tuple[str, ...]:
        """The roles whose agents this norm regulates (first part of each triple), in order."""
        return tuple(dict.fromkeys(t.role for t in self.triples))


@dataclass(frozen=True)
class Institution:
    """``⟨Arts, Roles, Acts, Norms⟩``; names are unique across the three sets."""

    name: str
    roles: tuple[str, ...]
    acts: tuple[str, ...]
    arts: tuple[str, ...]
    norms: tuple[Norm, ...]
    path: str | None = field(default=None, compare=False)

    @property
    def targets(self) -> tuple[str, ...]:
        """What may stand in a triple's third place: the arts, then the roles."""
        return self.arts + self.roles

    def role_index(self, name: str) -> int:
        return self.roles.index(name)

    def act_index(self, name: str) -> int:
        return self.acts.index(name)

    def target_index(self, name: str) -> int:
        return self.targets.index(name)
