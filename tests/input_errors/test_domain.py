"""Bad input: a domain file."""

from __future__ import annotations

import pytest

from normrl.domain import load_domain
from normrl.errors import DomainError

from .common import DOMAIN, column_of, expect_error, replace_line, write


BAD_DOMAINS = {
    "unknown-agent-in-can": (replace_line(DOMAIN, 5, "can: {roby: [pick], ann: [wave]}"), 5,
                             "roby", ["unknown agent 'roby' in 'can'", "did you mean 'robby'?",
                                      "expected one of ann, robby"]),
    "unknown-behavior-in-can": (replace_line(DOMAIN, 5, "can: {robby: [pick, trasnfer]}"), 5,
                                "trasnfer", ["unknown behavior 'trasnfer' for agent 'robby'",
                                             "did you mean 'transfer'?"]),
    "unknown-behavior-block-style": (replace_line(DOMAIN, 5, "can:\n  robby:\n  - pick\n  - pik"),
                                     8, "pik", ["unknown behavior 'pik'", "did you mean 'pick'?"]),
    "duplicate-agent": (replace_line(DOMAIN, 2, "agents: [robby, ann, robby]"), 2, "robby]",
                        ["duplicate agent 'robby' (first at line 2)"]),
    "duplicate-behavior": (replace_line(DOMAIN, 3, "behaviors: [pick, transfer, pick]"), 3,
                           "pick]", ["duplicate behavior 'pick'"]),
    "duplicate-object": (replace_line(DOMAIN, 4, "objects: [battery, register, battery]"), 4,
                         "battery]", ["duplicate object 'battery'"]),
    "duplicate-in-can": (replace_line(DOMAIN, 5, "can: {robby: [pick, transfer, pick]}"), 5,
                         "pick]", ["duplicate behavior 'pick' in can[robby]"]),
    "duplicate-agent-in-can": (replace_line(DOMAIN, 5, "can: {robby: [pick], robby: [wave]}"), 5,
                               "robby: [wave", ["duplicate key 'robby'"]),
    "agent-is-a-behavior": (replace_line(DOMAIN, 3, "behaviors: [pick, transfer, ann]"), 3, 12,
                            ["'ann' is both an agent and a behavior"]),
    "can-not-a-mapping": (replace_line(DOMAIN, 5, "can: [robby, pick]"), 5, 6,
                          ["expected a mapping for 'can', got a list"]),
    "missing-can": (DOMAIN.replace(DOMAIN.splitlines()[4] + "\n", ""), 1, 1,
                    ["missing key 'can'", "domain, agents, behaviors, objects, can"]),
    "unknown-key": (DOMAIN + "agnets: [bob]\n", 6, 1,
                    ["unknown key 'agnets'", "did you mean 'agents'?"]),
    "classes-builtin": (DOMAIN + "classes: {at: [agent, object]}\n", 6, "at:",
                        ["'at' is a built-in class and cannot be redeclared"]),
    "classes-unknown-kind": (DOMAIN + "classes: {has: [agent, obj]}\n", 6, "obj",
                             ["unknown entity kind 'obj' in class 'has'",
                              "did you mean 'object'?", "expected one of agent, behavior, object"]),
    "classes-no-kind": (DOMAIN + "classes: {has: []}\n", 6, "[]",
                        ["class 'has' needs at least one entity kind"]),
    "classes-not-a-mapping": (DOMAIN + "classes: [has]\n", 6, "[has]",
                              ["expected a mapping for 'classes', got a list"]),
    "classes-bad-name": (DOMAIN + "classes: {2has: [agent]}\n", 6, "2has",
                         ["'2has' in 'classes' is not a valid name"]),
    "classes-empty-value": (DOMAIN + "classes: {has: }\n", 6, 15,
                            ["expected a name or a list of names in classes[has], got nothing"]),
    "yaml-syntax": (replace_line(DOMAIN, 2, "agents: [robby, ann"), 3, 10,
                    ["YAML syntax error", "flow sequence started at line 2, column 9"]),
}


@pytest.mark.parametrize("case", BAD_DOMAINS)
def test_bad_domain_file(tmp_path, case):
    text, line, at, fragments = BAD_DOMAINS[case]
    path = write(tmp_path, "shop.domain.yaml", text)
    column = at if isinstance(at, int) else column_of(text, line, at)
    expect_error(lambda: load_domain(path), DomainError, path, line, column, *fragments)
