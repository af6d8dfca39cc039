"""Bad input: a trajectory (JSON lines)."""

from __future__ import annotations

import pytest

from normrl.domain import load_domain
from normrl.errors import TrajectoryError
from normrl.semantics.timeline import read_trajectory

from .common import GOOD_STEP, STORE_DOMAIN, expect_error, write


@pytest.fixture(scope="module")
def store_domain():
    return load_domain(STORE_DOMAIN)


# (the second line of a trajectory whose first line is fine, column or None, words)
BAD_TRAJECTORY_LINES = {
    "malformed-json": ('{"active": [["robby", "pick"]]', 31,
                       ["malformed JSON", "Expecting ',' delimiter", "one JSON object per line"]),
    "trailing-comma": ('{"active": [["robby", "pick"],]}', 31, ["malformed JSON"]),
    "indented-malformed-json": ('   {"active" [["robby", "pick"]]}', 14,
                                ["malformed JSON", "Expecting ':' delimiter"]),
    "unknown-class": ('{"actve": [["robby", "pick"]]}', None,
                      ["unknown class 'actve'", "did you mean 'active'?",
                       "expected one of active, at, has, near, used"]),
    "unknown-agent": ('{"active": [["roby", "pick"]]}', None,
                      ['unknown agent "roby" in \'active\'', "did you mean 'robby'?"]),
    "unknown-behavior": ('{"active": [["robby", "pik"]]}', None,
                         ['unknown behavior "pik"', "did you mean 'pick'?"]),
    "unknown-object": ('{"used": [["robby", "pick", "batery"]]}', None,
                       ['unknown object "batery" in \'used\'', "did you mean 'battery'?"]),
    "too-few-names": ('{"used": [["robby", "pick"]]}', None,
                      ["an atom of 'used' is [agent, behavior, object] (3 names)",
                       'got ["robby", "pick"]']),
    "too-many-names": ('{"at": [["robby", "door", "now"]]}', None,
                       ["an atom of 'at' is [agent, object] (2 names)"]),
    "atom-not-a-list": ('{"active": ["robby"]}', None, ["an atom of 'active'", 'got "robby"']),
    "atoms-not-a-list": ('{"active": "robby"}', None,
                         ["class 'active' must list its true atoms", "[[agent, behavior]]"]),
    "name-not-a-string": ('{"active": [["robby", 3]]}', None,
                          ["expected behavior names as strings in 'active', got 3"]),
    "line-is-an-array": ('[["robby", "pick"]]', None,
                         ["expected a JSON object mapping classes to atoms", "got an array"]),
    "line-is-a-number": ("17", None, ["expected a JSON object", "got a number"]),
    "line-is-null": ("null", None, ["expected a JSON object", "got null"]),
    "nested-too-deep": ("[" * 100_000 + "]" * 100_000, None, ["malformed JSON"]),
}


@pytest.mark.parametrize("case", BAD_TRAJECTORY_LINES)
def test_bad_trajectory_line(tmp_path, store_domain, case):
    bad, column, fragments = BAD_TRAJECTORY_LINES[case]
    path = write(tmp_path, "run.jsonl", f"{GOOD_STEP}\n{bad}\n{GOOD_STEP}\n")
    expect_error(lambda: read_trajectory(path, store_domain), TrajectoryError, path, 2, column,
                 *fragments)


def test_trajectory_line_numbers_count_blank_and_repeated_lines(tmp_path, store_domain):
    # repeated lines take a fast path that skips decoding: the bad one must still be found
    path = write(tmp_path, "run.jsonl", f"{GOOD_STEP}\n\n{GOOD_STEP}\n{GOOD_STEP}\n"
                                        '{"active": [["robby", "fly"]]}\n')
    expect_error(lambda: read_trajectory(path, store_domain), TrajectoryError, path, 5, None,
                 'unknown behavior "fly"')


def test_trajectory_not_utf8(tmp_path, store_domain):
    path = write(tmp_path, "run.jsonl", GOOD_STEP.encode() + b'\n{"active": [["r\xffbby"]]}\n')
    expect_error(lambda: read_trajectory(path, store_domain), TrajectoryError, path, 2, 16,
                 "not UTF-8 text", "0xff")


def test_trajectory_that_does_not_exist(tmp_path, store_domain):
    # no line to point at: the error names the file and why it cannot be read
    path = tmp_path / "missing.jsonl"
    expect_error(lambda: read_trajectory(path, store_domain), TrajectoryError, path, None, None,
                 "cannot read file", "No such file")
