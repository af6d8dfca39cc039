"""The typed frame: what a labeling function tells the monitor about one step.

A frame holds one bool array per state-variable class of the domain, shaped by the domain
(``active[A, B]``, ``used[A, B, O]``, ``at[A, O]``, ...). Build it by name, at trace time::

    spec = FrameSpec.of(domain)
    frame = spec.empty().set("active", "robby", "pick", value=picked)
    frame = spec.frame(active={("robby", "pick"): picked}, at={("robby", "register"): here})
    frame.active("robby", "pick")               # the traced bool

Names become indices in Python, so the helpers cost nothing in the compiled step. A plain
mapping ``{class: bool array of domain.shape(class)}`` is accepted wherever a frame is.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from normrl.domain import Domain
from normrl.errors import LabelingError, did_you_mean, expected_one_of


@dataclass(frozen=True)
class FrameSpec:
    """The names and shapes of a domain's frame (hashable, so it is static under ``jit``)."""

    domain: str
    agents: tuple[str, ...]
    behaviors: tuple[str, ...]
    objects: tuple[str, ...]
    classes: tuple[tuple[str, tuple[str, ...]], ...]  # (class, entity kinds)

    @classmethod
    def of(cls, domain: Domain) -> FrameSpec:
        return cls(domain.name, domain.agents, domain.behaviors, domain.objects,
                   tuple((c, tuple(kinds)) for c, kinds in domain.classes.items()))

    @property
    def class_names(self) -> tuple[str, ...]:
        return tuple(c for c, _ in self.classes)

    def kinds(self, cls: str) -> tuple[str, ...]:
        for name, kinds in self.classes:
            if name == cls:
                return kinds
        raise LabelingError(f"unknown class '{cls}'{did_you_mean(cls, self.class_names)} in "
                            f"domain '{self.domain}'; {expected_one_of(self.class_names)}")

    def names(self, kind: str) -> tuple[str, ...]:
        return {"agent": self.agents, "behavior": self.behaviors, "object": self.objects}[kind]

    def shape(self, cls: str) -> tuple[int, ...]:
        return tuple(len(self.names(kind)) for kind in self.kinds(cls))

    def index(self, cls: str, names: tuple[str, ...]) -> tuple[int, ...]:
        """The array index of ``cls(names...)``; fewer names than axes index a slice."""
        kinds = self.kinds(cls)
        if len(names) > len(kinds):
            raise LabelingError(f"class '{cls}' has {len(kinds)} arguments "
                                f"({', '.join(kinds)}), got {len(names)}: {', '.join(names)}")
        out = []
        for kind, name in zip(kinds, names):
            known = self.names(kind)
            if name not in known:
                raise LabelingError(f"unknown {kind} '{name}' in {cls}({', '.join(names)})"
                                    f"{did_you_mean(name, known)}; {expected_one_of(known)}")
            out.append(known.index(name))
        return tuple(out)

    def empty(self) -> Frame:
        """Every state variable false."""
        return Frame(self, {c: jnp.zeros(self.shape(c), bool) for c in self.class_names})

    def frame(self, **classes: Mapping[tuple[str, ...] | str, Any] | Any) -> Frame:
        """A frame from names: each class is a bool array of its shape or a mapping from
        name tuples (a single name for one-argument classes) to bools; the rest are false."""
        frame = self.empty()
        for cls, values in classes.items():
            if isinstance(values, Mapping):
                for names, value in values.items():
                    names = (names,) if isinstance(names, str) else tuple(names)
                    frame = frame.set(cls, *names, value=value)
            else:
                frame = frame.replace(cls, values)
        return frame


@jax.tree_util.register_pytree_node_class
class Frame(Mapping):
    """One step's state variables: a read-only mapping from class to bool array, with name
    helpers (``frame.at("robby", "register")``, ``frame.set(...)``)."""

    def __init__(self, spec: FrameSpec, values: Mapping[str, Any]):
        self.spec, self._values = spec, dict(values)

    def tree_flatten(self):
        names = self.spec.class_names
        return tuple(self._values[c] for c in names), self.spec

    @classmethod
    def tree_unflatten(cls, spec, children):
        return cls(spec, dict(zip(spec.class_names, children)))

    def __getitem__(self, cls: str):
        return self._values[cls]

    def __iter__(self):
        return iter(self._values)

    def __len__(self) -> int:
        return len(self._values)

    def __getattr__(self, cls: str):
        if cls.startswith("_") or cls == "spec":
            raise AttributeError(cls)
        if cls not in self.spec.class_names:
            raise AttributeError(f"frame of domain '{self.spec.domain}' has no class '{cls}'"
                                 f"{did_you_mean(cls, self.spec.class_names)}")
        return lambda *names: self._values[cls][self.spec.index(cls, names)]

    def set(self, cls: str, *names: str, value: Any = True) -> Frame:
        """A copy with ``cls(names...)`` set to ``value`` (a bool, traced or not)."""
        index = self.spec.index(cls, names)
        values = dict(self._values)
        values[cls] = values[cls].at[index].set(jnp.asarray(value, bool))
        return Frame(self.spec, values)

    def replace(self, cls: str, array: Any) -> Frame:
        """A copy with the whole of ``cls`` replaced by ``array`` (of the class's shape)."""
        values = dict(self._values)
        values[cls] = _checked(self.spec, cls, array, "Frame.replace")
        return Frame(self.spec, values)


def _checked(spec: FrameSpec, cls: str, array: Any, where: str):
    expected = spec.shape(cls)
    shape = tuple(np.shape(array))
    if shape != expected:
        raise LabelingError(f"{where}: class '{cls}' has shape {shape}; the domain "
                            f"'{spec.domain}' expects {expected} "
                            f"({', '.join(spec.kinds(cls))})")
    return jnp.asarray(array).astype(bool)


def as_frame(spec: FrameSpec, out: Any, where: str) -> dict[str, jax.Array]:
    """A labeling function's output (a :class:`Frame` or a mapping) as the monitor's frame:
    every class of the domain, checked for name and shape (missing classes are false). Raises
    one :class:`LabelingError` naming ``where``, the class and the expected shape."""
    if isinstance(out, Frame):
        if out.spec != spec:
            raise LabelingError(f"{where} returned a frame of domain '{out.spec.domain}'; "
                                f"expected one of domain '{spec.domain}'")
        return dict(out._values)
    if not isinstance(out, Mapping):
        raise LabelingError(f"{where} returned {type(out).__name__}; expected a Frame or a "
                            f"mapping from class ({', '.join(spec.class_names)}) to a bool array")
    frame = {}
    for cls in out:
        if cls not in spec.class_names:
            raise LabelingError(f"{where} returned unknown class '{cls}'"
                                f"{did_you_mean(str(cls), spec.class_names)} for domain "
                                f"'{spec.domain}'; {expected_one_of(spec.class_names)}")
        frame[cls] = _checked(spec, cls, out[cls], where)
    for cls in spec.class_names:
        if cls not in frame:
            frame[cls] = jnp.zeros(spec.shape(cls), bool)
    return frame
