"""The qualifier registry.

A qualifier is everything normrl needs to know about one kind of norm:

* ``arity`` — how many triples it takes (``mustUse`` 1, ``before`` 2);
* ``reads`` — the state-variable classes it looks at (``active``, ``used``, ``at``, ...),
  used to check that a domain provides them and that a grounding gives objects to its arts;
* ``reference(prefix, triples) -> (fulfilled, violated)`` — its definition applied
  literally to a whole trajectory prefix, in plain Python (see :mod:`.reference`);
* ``init(triples, xp) -> summary``, ``update(summary, frame, triples, xp) -> summary`` and
  ``verdict(summary, triples, xp) -> (fulfilled, violated, final)`` — the incremental
  monitor: a fixed-size summary of the prefix, updated in O(1) per step, written against
  the array namespace ``xp`` (:mod:`.xp`), so one definition runs on NumPy and on JAX.

Built-ins live in :mod:`.builtins`; users add their own with :func:`register_qualifier`,
which tries the monitor once on NumPy (:mod:`.trial`) and refuses one that cannot run there.
Names are matched case-insensitively (the paper writes both ``mustUse`` and ``MustUse``).
"""

from __future__ import annotations

from normrl.errors import QualifierError
from normrl.semantics import builtins
from normrl.semantics.trial import try_on_numpy
from normrl.semantics.qualifier import (  # noqa: F401 - re-exported
    KNOWN_CLASSES_FOR_TARGETS,
    MONITOR_ARGUMENTS,
    Qualifier,
)

_REGISTRY: dict[str, Qualifier] = {}
_builtins_loaded = False


def _ensure_builtins() -> None:
    global _builtins_loaded
    if not _builtins_loaded:
        _builtins_loaded = True
        for qualifier in builtins.BUILTINS:
            _REGISTRY.setdefault(qualifier.name.lower(), qualifier)


def register_qualifier(qualifier: Qualifier, *, replace: bool = False) -> Qualifier:
    """Add a qualifier; refuses to shadow an existing name unless ``replace=True``, and one
    whose monitor cannot run on the NumPy backend (the error names the function)."""
    _ensure_builtins()
    key = qualifier.name.lower()
    if key in _REGISTRY and not replace:
        raise QualifierError(f"a qualifier named '{_REGISTRY[key].name}' is already registered; "
                             "pass replace=True to override it")
    try_on_numpy(qualifier)
    _REGISTRY[key] = qualifier
    return qualifier


def unregister_qualifier(name: str) -> None:
    _ensure_builtins()
    _REGISTRY.pop(name.lower(), None)


def get_qualifier(name: str) -> Qualifier | None:
    _ensure_builtins()
    return _REGISTRY.get(name.lower())


def registered_qualifiers() -> dict[str, Qualifier]:
    """Registered qualifiers by their canonical name."""
    _ensure_builtins()
    return {q.name: q for q in _REGISTRY.values()}
