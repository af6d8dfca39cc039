"""register_qualifier tries a user monitor on NumPy and refuses, with one line naming the
qualifier and the cause, one that cannot run there."""

from __future__ import annotations

import pytest

from normrl.errors import QualifierError
from normrl.semantics.builtins import _not_violated_verdict, _violated_init
from normrl.semantics.ops import activations, any_pair
from normrl.semantics.qualifiers import Qualifier, register_qualifier, registered_qualifiers

REFERENCE = registered_qualifiers()["mustNot"].reference


def _qualifier(update, init=_violated_init, name="odd"):
    return Qualifier(name, 1, frozenset({"active"}), REFERENCE, init, update,
                     _not_violated_verdict)


def test_a_function_numpy_lacks_is_named_at_registration():
    def update(summary, frame, triples, xp):
        return {"violated": summary["violated"] | xp.cumprod(frame["active"]).any()}

    with pytest.raises(QualifierError, match=r"qualifier 'odd': update uses 'cumprod', which "
                                             "the NumPy backend lacks"):
        register_qualifier(_qualifier(update))
    assert "odd" not in registered_qualifiers()


def test_jax_only_array_methods_are_named_at_registration():
    def init(triples, xp):
        return {"violated": xp.zeros((2,), dtype=xp.bool).at[0].set(False)[0]}

    with pytest.raises(QualifierError, match="qualifier 'odd': init uses 'at'"):
        register_qualifier(_qualifier(lambda s, f, t, xp: s, init=init))


def test_calling_jax_numpy_directly_is_refused():
    import jax.numpy as jnp

    def update(summary, frame, triples, xp):
        return {"violated": summary["violated"] | jnp.any(activations(frame, triples[0]))}

    with pytest.raises(QualifierError, match="update returned a JAX array on the NumPy"):
        register_qualifier(_qualifier(update))


def test_updating_the_summary_in_place_is_refused():
    def update(summary, frame, triples, xp):
        violated = summary["violated"]
        violated |= any_pair(activations(frame, triples[0]), xp)
        return {"violated": violated}

    def init(triples, xp):
        return {"violated": xp.zeros((1,), dtype=xp.bool)}

    with pytest.raises(QualifierError, match="update changed its summary in place"):
        register_qualifier(_qualifier(update, init=init))


def test_a_reduction_over_a_leading_axis_is_refused():
    def update(summary, frame, triples, xp):
        return {"violated": summary["violated"] | xp.any(activations(frame, triples[0]))}

    with pytest.raises(QualifierError, match="on a batch of frames"):
        register_qualifier(_qualifier(update))


def test_the_old_signature_without_xp_is_explained():
    with pytest.raises(QualifierError, match=r"update must take \(summary, frame, triples, xp\)"):
        _qualifier(lambda summary, frame, triples: summary)
