"""The :class:`Qualifier` type: one kind of norm, as :mod:`.qualifiers` registers it."""

from __future__ import annotations

import inspect
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from normrl.errors import QualifierError

KNOWN_CLASSES_FOR_TARGETS = frozenset({"used", "at"})
MONITOR_ARGUMENTS = {"init": "triples, xp", "update": "summary, frame, triples, xp",
                     "verdict": "summary, triples, xp"}


@dataclass(frozen=True)
class Qualifier:
    """One kind of norm: its arity, what it reads, its reference rule and its monitor."""

    name: str
    arity: int
    reads: frozenset[str]
    reference: Callable[..., tuple[bool, bool]]
    init: Callable[..., Any]
    update: Callable[..., Any]
    verdict: Callable[..., tuple[Any, Any, Any]]
    description: str = ""

    def __post_init__(self) -> None:
        if not self.name.isidentifier():
            raise QualifierError(f"qualifier name '{self.name}' is not an identifier")
        if self.arity < 1:
            raise QualifierError(f"qualifier '{self.name}' must take at least one triple")
        object.__setattr__(self, "reads", frozenset(self.reads))
        if "active" not in self.reads:
            raise QualifierError(f"qualifier '{self.name}' must read 'active': every norm is "
                                 "about activations of grounded behaviors")
        for attribute in ("reference", "init", "update", "verdict"):
            if not callable(getattr(self, attribute)):
                raise QualifierError(f"qualifier '{self.name}': {attribute} is not callable")
        for attribute, arguments in MONITOR_ARGUMENTS.items():
            _check_arguments(self.name, attribute, getattr(self, attribute), arguments)

    @property
    def reads_targets(self) -> bool:
        """Whether the third part of its triples matters (it reads ``used`` or ``at``)."""
        return bool(self.reads & KNOWN_CLASSES_FOR_TARGETS)


def _check_arguments(name: str, attribute: str, function: Callable, arguments: str) -> None:
    try:
        signature = inspect.signature(function)
    except (TypeError, ValueError):  # builtins without a signature: let the trial tell
        return
    try:
        signature.bind(*arguments.split(", "))
    except TypeError:
        raise QualifierError(
            f"qualifier '{name}': {attribute} must take ({arguments}), got "
            f"{attribute}{signature}; the array namespace xp (xp.any, xp.zeros_like, ...) "
            "replaces jax.numpy, so that the same monitor runs on NumPy and on JAX") from None
