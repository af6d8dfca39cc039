"""A user-defined qualifier: ``neverAt(r, α, κ)`` — the act is never performed at the art.

For instance ``neverAt(Buyer, Pick, Register)``: do not take goods from the register.
V ⇔ ∃ an activation (a, b, t) with at(a, t); F ⇔ ¬V. A violation is final.

Register it before loading an institution that uses it:

    import never_at            # or: from never_at import NEVER_AT
    normrl.register_qualifier(never_at.NEVER_AT)

The monitor (``init``, ``update``, ``verdict``) is written once, against the array namespace
``xp`` it is handed: the same code runs on NumPy (the wrappers, ``normrl verify``) and on JAX
(the environments' jitted steps). Reductions are over trailing axes (``axis=-1``,
``x[..., None]``), so it also steps a batch of frames at once.
"""

from __future__ import annotations

from normrl import Qualifier
from normrl.semantics.ops import activations, any_pair, at_target


def reference(prefix, triples):
    """The definition, literally: V ⇔ ∃a∈A_r, b∈B_α, t: act(a,b,t) ∧ at(a,t)."""
    (triple,) = triples
    violated = any(prefix.act(a, b, t) and prefix.at(a, t, triple.objects)
                   for a, b in triple.pairs for t in prefix.times)
    return not violated, violated


def init(triples, xp):
    return {"violated": xp.zeros((), dtype=xp.bool)}


def update(summary, frame, triples, xp):
    (triple,) = triples
    there = activations(frame, triple) & at_target(frame, triple, xp)[..., None]
    return {"violated": summary["violated"] | any_pair(there, xp)}


def verdict(summary, triples, xp):
    violated = summary["violated"]
    return ~violated, violated, violated  # fulfilled, violated, final


NEVER_AT = Qualifier("neverAt", arity=1, reads=frozenset({"active", "at"}),
                     reference=reference, init=init, update=update, verdict=verdict,
                     description="the act is never performed at the art")
