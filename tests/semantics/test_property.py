"""The monitor equals the reference after every prefix (docs/semantics.md §4), on both backends
(JAX and NumPy), for every registered qualifier, the user-defined one of the docs included."""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from normrl.semantics.builtins import BUILTINS, _pairwise_init, _pairwise_verdict
from normrl.semantics.ops import activations, all_pairs, any_pair
from normrl.semantics.qualifiers import (
    Qualifier,
    register_qualifier,
    registered_qualifiers,
    unregister_qualifier,
)
from normrl.testing import check_qualifier, mismatches, random_case

SETTINGS = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.large_base_example, HealthCheck.data_too_large])


class HypothesisChooser:
    def __init__(self, data):
        self.data = data

    def integer(self, low: int, high: int) -> int:
        return self.data.draw(st.integers(low, high))


QUALIFIER_NAMES = [q.name for q in BUILTINS] + ["neverAt"]


@pytest.mark.parametrize("name", QUALIFIER_NAMES)
@settings(max_examples=300, **SETTINGS)
@given(data=st.data())
def test_single_norm_monitor_equals_reference(never_at, name, data):
    qualifier = registered_qualifiers()[name]
    case = random_case(HypothesisChooser(data), [qualifier], max_norms=1)
    assert mismatches(case, backends=("jax", "numpy")) == [], case.describe()


@settings(max_examples=150, **SETTINGS)
@given(data=st.data())
def test_institution_monitor_equals_reference(never_at, data):
    qualifiers = list(registered_qualifiers().values())
    case = random_case(HypothesisChooser(data), qualifiers, max_norms=4)
    assert mismatches(case, backends=("jax", "numpy")) == [], case.describe()


def _before_without_late_check_update(summary, frame, triples, xp):
    first, second = triples
    act1, act2 = activations(frame, first), activations(frame, second)
    early = any_pair(act2, xp) & ~all_pairs(summary["seen1"], first, xp)
    return {"violated": summary["violated"] | early,
            "seen1": summary["seen1"] | act1, "seen2": summary["seen2"] | act2}


def test_checker_catches_a_wrong_monitor():
    """A monitor that forgets "pick, pay, pick again" must be caught by the same checker."""
    reference_before = registered_qualifiers()["before"].reference
    broken = Qualifier("brokenBefore", 2, frozenset({"active"}), reference_before,
                       _pairwise_init, _before_without_late_check_update, _pairwise_verdict)
    register_qualifier(broken)
    try:
        for backend in ("jax", "numpy"):
            with pytest.raises(AssertionError, match=f"{backend} monitor"):
                check_qualifier(broken, examples=200, backends=(backend,))
    finally:
        unregister_qualifier("brokenBefore")
