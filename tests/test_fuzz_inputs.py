"""A small seeded run of benchmarks/fuzz_inputs.py: mutated shipped files and damaged
checkpoints through the real loaders, in a worker process, with none crashing or hanging."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


@pytest.fixture(scope="module")
def fuzz_inputs():
    sys.path.insert(0, str(BENCHMARKS))  # the spawned worker imports it by name, like us
    try:
        import fuzz_inputs
        yield fuzz_inputs
    finally:
        sys.path.remove(str(BENCHMARKS))


def test_a_seeded_run_has_no_crash_hang_or_silent_load(fuzz_inputs):
    result = fuzz_inputs.fuzz(inputs=300, checkpoints=150, seed=7, timeout=20, examples=3)
    total = result["total"]
    assert sum(total.values()) == 450
    assert fuzz_inputs.failures(result) == 0, result["examples"]
    assert total.get("clean", 0) > 200  # most mutations are errors, and clean ones
    assert set(result["by_kind"]) == {"institution", "domain", "grounding", "setting",
                                      "trajectory", "checkpoint"}


def test_the_fuzzer_sees_a_crash(fuzz_inputs, tmp_path):
    """The classifier is no stub: an exception that is not a NormrlError counts as a crash,
    and an error naming no file does too."""
    state: dict = {}
    path = tmp_path / "000001~store.yaml"
    path.write_bytes(b"institution: [")
    assert fuzz_inputs._classify("institution", path, False, state)[0] == "clean"
    original = fuzz_inputs._load

    def crashing(kind, path, state):
        raise KeyError("boom")
    fuzz_inputs._load = crashing
    try:
        outcome, detail = fuzz_inputs._classify("institution", path, False, state)
    finally:
        fuzz_inputs._load = original
    assert outcome == "crash" and "KeyError" in detail


def test_the_fuzzer_sees_a_hang_and_carries_on(fuzz_inputs):
    pool = fuzz_inputs.Pool("text", timeout=1e-4)
    try:
        big = b"roles: [" + b"r, " * 300_000 + b"]\n"
        assert pool.run(("institution", "000001~store.yaml", big, False))[0] == "hang"
        outcome, detail, _ = pool.run(("domain", "000002~store-3.domain.yaml", b"{}", False),
                                      timeout=120)
        assert outcome == "clean", detail  # a fresh worker took over
    finally:
        pool.close()
