"""Norm semantics: the qualifier registry and the literal reference evaluator (the
specification). The incremental monitor, an optimisation of it tested equal to it, is
:mod:`normrl.monitor`, one layer up: it runs an institution under a grounding."""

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
