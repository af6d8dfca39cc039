"""Norm semantics: the qualifier registry, the literal reference evaluator (the
specification) and the incremental JAX monitor (an optimisation of it), side by side."""

from normrl.semantics.qualifiers import (
    Qualifier,
    get_qualifier,
    register_qualifier,
    registered_qualifiers,
    unregister_qualifier,
)

__all__ = [
    "Qualifier",
    "get_qualifier",
    "register_qualifier",
    "registered_qualifiers",
    "unregister_qualifier",
]
