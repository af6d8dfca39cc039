"""Bad input any YAML file can hold: anchors and aliases, deep nesting, too many values,
a file too big, a second document. Each is refused early with file:line:col."""

from __future__ import annotations

import resource

import pytest

from normrl._yaml import MAX_BYTES, MAX_DEPTH, MAX_NODES
from normrl.errors import GroundingError, SpecError
from normrl.grounding import load_grounding
from normrl.institution.loader import load_institution

from .common import GROUNDING, INSTITUTION, expect_error, write


def test_recursive_alias_is_refused(tmp_path):
    path = write(tmp_path, "x.yaml", "institution: &x [*x]")
    expect_error(lambda: load_institution(path), SpecError, path, 1, 14,
                 "YAML anchors are not supported (found '&x')")


def test_alias_is_refused_where_it_is_used(tmp_path):
    text = GROUNDING + "other: *undefined\n"
    path = write(tmp_path, "g.yaml", text)
    with pytest.raises(GroundingError) as info:
        load_grounding(path)
    assert info.value.line == 5 and "\n" not in str(info.value)


def alias_bomb(levels: int = 9) -> str:
    lines = ['a0: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for level in range(1, levels):
        previous = f"*a{level - 1}"
        lines.append(f"a{level}: &a{level} [{', '.join([previous] * 9)}]")
    return "grounding:\n  roles: {}\n" + "\n".join(lines) + "\n"


def test_alias_bomb_is_refused_before_it_grows(tmp_path):
    path = write(tmp_path, "bomb.grounding.yaml", alias_bomb())
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    expect_error(lambda: load_grounding(path), GroundingError, path, 3, 5,
                 "YAML anchors are not supported (found '&a0')")
    grown_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before
    assert grown_kib < 50_000


@pytest.mark.parametrize("bracket", ["[", "{"])
def test_deep_nesting_names_the_limit(tmp_path, bracket):
    path = write(tmp_path, "deep.yaml", bracket * 490)
    expect_error(lambda: load_institution(path), SpecError, path, 1, MAX_DEPTH + 1,
                 f"nested too deeply: the limit is {MAX_DEPTH} levels")


def test_nesting_within_the_limit_is_not_a_depth_error(tmp_path):
    text = "institution: " + "[" * (MAX_DEPTH - 1) + "]" * (MAX_DEPTH - 1) + "\n"
    path = write(tmp_path, "nested.yaml", text)
    with pytest.raises(SpecError) as info:
        load_institution(path)
    assert "nested too deeply" not in info.value.message


def test_too_many_values_names_the_limit(tmp_path):
    text = "roles: [" + ", ".join(f"r{i}" for i in range(MAX_NODES)) + "]\n"
    path = write(tmp_path, "many.yaml", text)
    error = expect_error(lambda: load_institution(path), SpecError, path, 1,
                         # the mapping, its key and the list come first
                         text.index(f"r{MAX_NODES - 3},") + 1, "too many values")
    assert f"{MAX_NODES:,}" in error.message


def test_a_file_over_the_size_limit_is_refused_unread(tmp_path):
    path = write(tmp_path, "big.yaml", "# " + "x" * MAX_BYTES + "\n")
    expect_error(lambda: load_institution(path), SpecError, path, None, None,
                 "the file is too big")


def test_a_one_megabyte_file_of_small_values_stops_at_the_value_limit(tmp_path):
    """How long the worst ≤ 1 MB file takes is measured by benchmarks/fuzz_inputs.py."""
    text = "roles: [" + ", ".join(["r"] * (2**20 // 3)) + "]\n"
    path = write(tmp_path, "wide.yaml", text)
    expect_error(lambda: load_institution(path), SpecError, path, 1,
                 len("roles: [") + 3 * (MAX_NODES - 3) + 1, "too many values")


def test_a_second_document_is_refused(tmp_path):
    path = write(tmp_path, "two.yaml", INSTITUTION + "---\n" + INSTITUTION)
    expect_error(lambda: load_institution(path), SpecError, path, 8, 1,
                 "expected a single document")


def test_a_fifo_is_refused_without_blocking(tmp_path):
    import os

    path = tmp_path / "pipe.yaml"
    os.mkfifo(path)
    # opening a FIFO for reading blocks until a writer comes; keep one open
    writer = os.open(path, os.O_RDWR | os.O_NONBLOCK)
    try:
        expect_error(lambda: load_institution(path), SpecError, path, None, None,
                     "not a regular file")
    finally:
        os.close(writer)
