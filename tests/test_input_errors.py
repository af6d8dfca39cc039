"""Bad input: every kind gives one clear, typed error that names the file, line and column.

Each case goes through the real loaders (files written to ``tmp_path``), checks the
exception type and its ``path``/``line``/``column``, and the words that say what was
expected; the last section checks that ``normrl verify`` prints the same error as one
line on stderr with exit status 2.
"""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from normrl.cli import main
from normrl.domain import load_domain
from normrl.errors import DomainError, GroundingError, NormrlError, SpecError, TrajectoryError
from normrl.grounding import load_grounding
from normrl.institution.loader import load_institution
from normrl.semantics.timeline import read_trajectory
from normrl.setting import load_setting

ROOT = Path(__file__).resolve().parents[1]
STORE_DOMAIN = ROOT / "institutions" / "store-3.domain.yaml"

INSTITUTION = """\
institution: Store
roles: [Buyer, Seller]
acts: [GetGoods, Pay]
arts: [Goods, PayPlace]
norms:
  - mustUse(Buyer, GetGoods, Goods)
  - mustAt(Buyer, Pay, PayPlace)
"""
DOMAIN = """\
domain: shop
agents: [robby, ann]
behaviors: [pick, transfer, wave]
objects: [battery, register]
can: {robby: [pick, transfer], ann: [wave]}
"""
GROUNDING = """\
grounding:
  roles: {Buyer: [robby]}
  acts: {GetGoods: [pick], Pay: [transfer]}
  arts: {Goods: [battery], PayPlace: [register]}
"""
GOOD_STEP = '{"active": [["robby", "pick"]], "used": [["robby", "pick", "battery"]]}'


def write(tmp_path: Path, name: str, text: str | bytes) -> Path:
    path = tmp_path / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, encoding="utf-8")
    return path


def column_of(text: str, line: int, needle: str) -> int:
    """1-based column of the first ``needle`` on 1-based ``line`` of ``text``."""
    source_line = text.splitlines()[line - 1]
    assert needle in source_line, (needle, source_line)
    return source_line.index(needle) + 1


def expect_error(call: Callable[[], object], cls: type[NormrlError], path: Path, line: int | None,
                 column: int | None, *fragments: str) -> NormrlError:
    """Run ``call``; it must raise exactly ``cls`` located at path:line:column, naming fragments."""
    with pytest.raises(NormrlError) as info:
        call()
    error = info.value
    assert type(error) is cls, f"{type(error).__name__}: {error}"
    assert (error.path, error.line, error.column) == (str(path), line, column), str(error)
    text = str(error)
    assert "\n" not in text
    where = ":".join(str(part) for part in (path, line, column) if part is not None)
    assert text.startswith(f"{where}: "), text
    for fragment in fragments:
        assert fragment in error.message, f"{fragment!r} not in {error.message!r}"
    return error


# ---------------------------------------------------------------------------------------------
# institution


def institution_with_norm(norm_line: str) -> str:
    """The institution with its first norm (line 6) replaced by ``norm_line``."""
    lines = INSTITUTION.splitlines()
    lines[5] = norm_line
    return "\n".join(lines) + "\n"


# (norm as written, text its error points at, words of the message)
BAD_NORMS = [
    ("mustUse(Buyr, GetGoods, Goods)", "Buyr",
     ["unknown role 'Buyr'", "did you mean 'Buyer'?", "first place"]),
    ("mustUse(Buyer, GetGood, Goods)", "GetGood,",
     ["unknown act 'GetGood'", "did you mean 'GetGoods'?", "second place"]),
    ("mustUse(Buyer, GetGoods, Good)", "Good)",
     ["unknown art or role 'Good'", "did you mean 'Goods'?", "third place"]),
    ("mustUse(Buyer, GetGoods, Shelf)", "Shelf", ["unknown art or role 'Shelf'"]),
    ("before((Buyer, GetGoods, Goods), (Buyer, Pai, PayPlace))", "Pai",
     ["unknown act 'Pai'", "did you mean 'Pay'?", "triple 2"]),
    ("mustUse(GetGoods, Buyer, Goods)", "GetGoods",
     ["expected a role in the first place", "found act 'GetGoods'", "(role, act, art or role)"]),
    ("mustUse(Buyer, Goods, GetGoods)", "Goods",
     ["expected an act in the second place", "found art 'Goods'"]),
    ("mustUse(Buyer, GetGoods, Pay)", "Pay",
     ["expected an art or role in the third place", "found act 'Pay'"]),
    ("mustuse2(Buyer, GetGoods, Goods)", "mustuse2",
     ["unknown qualifier 'mustuse2'", "did you mean 'mustUse'?", "expected one of", "before"]),
    ("mustUze(Buyer, GetGoods, Goods)", "mustUze",
     ["unknown qualifier 'mustUze'", "did you mean 'mustUse'?"]),
    ("before(Buyer, GetGoods, Goods)", "before",
     ["before takes 2 triples, got 1", "expected before((role, act, art), (role, act, art))"]),
    ("before((Buyer, GetGoods, Goods))", "before", ["before takes 2 triples, got 1"]),
    ("mustUse((Buyer, GetGoods, Goods), (Buyer, Pay, PayPlace))", "mustUse",
     ["mustUse takes 1 triple, got 2", "expected mustUse(role, act, art)"]),
    ("mustUse(Buyer, GetGoods, Goods, Goods)", ", Goods)",
     ["expected ')' closing mustUse(...), found ','", "exactly three parts"]),
    ("mustUse(Buyer, GetGoods)", ")", ["expected ',' after the act, found ')'"]),
    ("mustUse Buyer, GetGoods, Goods)", "Buyer", ["expected '(' after mustUse, found 'Buyer'"]),
    ("mustUse(Buyer, GetGoods, Goods))", "))", []),  # located below: the second ')'
    ("mustUse(Buyer; GetGoods, Goods)", ";", ["unexpected character ';'"]),
    ("mustUse(Buyer, Get$Goods, Goods)", "$", ["unexpected character '$'"]),
]


@pytest.mark.parametrize(("norm", "at", "fragments"), BAD_NORMS, ids=[n for n, _, _ in BAD_NORMS])
def test_bad_norm_points_at_the_offending_name(tmp_path, norm, at, fragments):
    text = institution_with_norm(f"  - {norm}")
    path = write(tmp_path, "store.yaml", text)
    column = column_of(text, 6, at) + (1 if at == "))" else 0)
    error = expect_error(lambda: load_institution(path), SpecError, path, 6, column, *fragments)
    if at == "))":
        assert "expected the end of the norm, found ')'" in error.message


def test_missing_parenthesis_points_just_past_the_norm(tmp_path):
    text = institution_with_norm("  - mustUse(Buyer, GetGoods, Goods")
    path = write(tmp_path, "store.yaml", text)
    # "  - " then 30 characters: the ')' was expected in column 35
    expect_error(lambda: load_institution(path), SpecError, path, 6, 35,
                 "expected ')' closing mustUse(...), found the end of the norm",
                 "in norm 'mustUse(Buyer, GetGoods, Goods'")


@pytest.mark.parametrize("quote", ['"', "'"])
def test_quoted_norm_column_counts_the_opening_quote(tmp_path, quote):
    text = institution_with_norm(f"  - {quote}mustUse(Buyer, GetGoods, Gods){quote}")
    path = write(tmp_path, "store.yaml", text)
    # 'Gods' starts in column 31 of the line: 4 for "  - ", 1 for the quote, then 26 characters
    expect_error(lambda: load_institution(path), SpecError, path, 6, 31,
                 "unknown art or role 'Gods'", "did you mean 'Goods'?")


def test_norm_written_over_two_lines_points_at_the_second(tmp_path):
    text = institution_with_norm("  - before((Buyer, GetGoods, Goods),\n"
                                 "           (Buyer, Pai, PayPlace))")
    path = write(tmp_path, "store.yaml", text)
    expect_error(lambda: load_institution(path), SpecError, path, 7, column_of(text, 7, "Pai"),
                 "unknown act 'Pai'")


def test_folded_block_norm_points_into_the_block(tmp_path):
    text = institution_with_norm("  - >\n    mustUse(Buyer, GetGoods, Gods)")
    path = write(tmp_path, "store.yaml", text)
    expect_error(lambda: load_institution(path), SpecError, path, 7, column_of(text, 7, "Gods"),
                 "unknown art or role 'Gods'")


def test_unquoted_norms_in_a_flow_list_get_a_hint(tmp_path):
    # YAML splits [mustUse(Buyer, GetGoods, Goods)] at its commas
    text = INSTITUTION.replace("norms:\n  - mustUse(Buyer, GetGoods, Goods)\n"
                               "  - mustAt(Buyer, Pay, PayPlace)\n",
                               "norms: [mustUse(Buyer, GetGoods, Goods)]\n")
    path = write(tmp_path, "store.yaml", text)
    expect_error(lambda: load_institution(path), SpecError, path, 5,
                 column_of(text, 5, "mustUse") + len("mustUse(Buyer"),
                 "expected ',' after the role, found the end of the norm", "quote each norm")


def replace_line(text: str, line: int, new: str) -> str:
    lines = text.splitlines()
    lines[line - 1] = new
    return "\n".join(lines) + "\n"


# (file text, line, needle for the column (or a column), words of the message)
BAD_INSTITUTIONS = {
    "yaml-unclosed-bracket": (INSTITUTION.replace("[Buyer, Seller]", "[Buyer, Seller"),
                              3, 5, ["YAML syntax error", "expected ',' or ']'",
                                           "flow sequence started at line 2, column 8"]),
    "yaml-bad-indentation": (INSTITUTION.replace("roles:", " roles:"), 2, 7,
                             ["YAML syntax error", "mapping values are not allowed here"]),
    "yaml-unclosed-quote": (institution_with_norm('  - "mustUse(Buyer, GetGoods, Goods)'), 8, 1,
                            ["YAML syntax error", "quoted scalar started at line 6, column 5"]),
    "yaml-duplicate-key": (INSTITUTION + "roles: [Clerk]\n", 8, 1,
                           ["duplicate key 'roles' (first at line 2)"]),
    "duplicate-role": (replace_line(INSTITUTION, 2, "roles: [Buyer, Seller, Buyer]"), 2,
                       "Buyer]", ["duplicate name 'Buyer'", "already declared as role at line 2"]),
    "role-also-act": (replace_line(INSTITUTION, 3, "acts: [GetGoods, Pay, Buyer]"), 3, "Buyer",
                      ["duplicate name 'Buyer'", "already declared as role at line 2"]),
    "act-also-art": (replace_line(INSTITUTION, 4, "arts: [Goods, PayPlace, Pay]"), 4, "Pay]",
                     ["duplicate name 'Pay'", "already declared as act at line 3"]),
    "missing-arts": (INSTITUTION.replace("arts: [Goods, PayPlace]\n", ""), 1, 1,
                     ["missing key 'arts'", "institution, roles, acts, arts, norms"]),
    "missing-norms": (INSTITUTION.split("norms:")[0], 1, 1, ["missing key 'norms'"]),
    "unknown-top-level-key": (INSTITUTION + "nroms: []\n", 8, 1,
                              ["unknown key 'nroms'", "did you mean 'norms'?", "expected one of"]),
    "other-top-level-key": (INSTITUTION + "version: 2\n", 8, 1,
                            ["unknown key 'version'", "expected one of acts, arts, institution"]),
    "norm-is-a-list": (institution_with_norm("  - [Buyer, GetGoods, Goods]"), 6, 5,
                       ["expected a norm such as mustUse(Buyer, GetGoods, Goods)", "got a list"]),
    "norm-is-a-mapping": (institution_with_norm("  - mustUse(Buyer: GetGoods)"), 6, 5,
                          ["expected a norm", "got a mapping", "quote a norm that contains ': '"]),
    "norm-is-empty": (institution_with_norm("  - ''"), 6, 6,
                      ["expected a qualifier name such as mustUse or before"]),
    "norms-not-a-list": (INSTITUTION.split("norms:")[0] + "norms: mustUse(Buyer, Pay, Goods)\n",
                         5, 8, ["expected a list of norms under 'norms'"]),
    "duplicate-norm": (INSTITUTION + "  - mustUse(Buyer, GetGoods, Goods)\n", 8, 5,
                       ["duplicate norm mustUse(Buyer, GetGoods, Goods)"]),
    "bad-name": (replace_line(INSTITUTION, 2, "roles: [Buyer, 2nd-Buyer]"), 2, "2nd",
                 ["'2nd-Buyer' in roles is not a valid name"]),
    "roles-empty-value": (replace_line(INSTITUTION, 2, "roles:"), 2, 7,
                          ["expected a name or a list of names in roles, got nothing"]),
    "not-a-mapping": ("- mustUse(Buyer, GetGoods, Goods)\n", 1, 1,
                      ["expected a mapping for an institution, got a list"]),
    "empty-file": ("# nothing yet\n", 1, 1, ["the file is empty; expected a YAML mapping"]),
}


@pytest.mark.parametrize("case", BAD_INSTITUTIONS)
def test_bad_institution_file(tmp_path, case):
    text, line, at, fragments = BAD_INSTITUTIONS[case]
    path = write(tmp_path, "store.yaml", text)
    column = at if isinstance(at, int) else column_of(text, line, at)
    expect_error(lambda: load_institution(path), SpecError, path, line, column, *fragments)


def test_institution_not_utf8(tmp_path):
    path = write(tmp_path, "store.yaml", INSTITUTION.encode().replace(b"Seller", b"Sel\xffer"))
    expect_error(lambda: load_institution(path), SpecError, path, 2, 19, "not UTF-8 text",
                 "0xff")


def test_institution_file_that_does_not_exist(tmp_path):
    path = tmp_path / "missing.yaml"
    expect_error(lambda: load_institution(path), SpecError, path, None, None, "cannot read file")


# ---------------------------------------------------------------------------------------------
# domain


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


# ---------------------------------------------------------------------------------------------
# grounding


@pytest.fixture
def institution_and_domain(tmp_path):
    return (load_institution(write(tmp_path, "store.yaml", INSTITUTION)),
            load_domain(write(tmp_path, "shop.domain.yaml", DOMAIN)))


BAD_GROUNDINGS = {
    "unknown-role": (GROUNDING.replace("{Buyer:", "{Buyr:"), 2, "Buyr",
                     ["unknown role 'Buyr'", "did you mean 'Buyer'?", "grounding.roles",
                      "expected one of Buyer, Seller"]),
    "unknown-act": (GROUNDING.replace("{GetGoods:", "{GetGood:"), 3, "GetGood",
                    ["unknown act 'GetGood'", "did you mean 'GetGoods'?"]),
    "unknown-art": (GROUNDING.replace("{Goods:", "{Good:"), 4, "Good",
                    ["unknown art 'Good'", "did you mean 'Goods'?"]),
    "unknown-agent": (GROUNDING.replace("[robby]", "[roby]"), 2, "roby",
                      ["unknown agent 'roby' for role 'Buyer'", "did you mean 'robby'?",
                       "the domain 'shop' has robby, ann"]),
    "unknown-behavior": (GROUNDING.replace("[pick]", "[pik]"), 3, "pik",
                         ["unknown behavior 'pik' for act 'GetGoods'", "did you mean 'pick'?"]),
    "unknown-object": (GROUNDING.replace("[battery]", "[batery]"), 4, "batery",
                       ["unknown object 'batery' for art 'Goods'", "did you mean 'battery'?"]),
    "inadmissible": (GROUNDING.replace("[robby]", "[robby, ann]"), 3, "GetGoods",
                     ["not admissible", "agent 'ann'", "role 'Buyer'", "act 'GetGoods'",
                      "mustUse(Buyer, GetGoods, Goods)", "grounded to 'GetGoods' (pick)",
                      "can[ann] of the domain (wave)"]),
    "role-grounds-no-agent": (GROUNDING.replace("{Buyer: [robby]}", "{Seller: [robby]}"), 2,
                              "roles", ["role 'Buyer' grounds no agent",
                                        "mustUse(Buyer, GetGoods, Goods)", "grounding.roles"]),
    "role-grounds-empty-list": (GROUNDING.replace("[robby]", "[]"), 2, "roles",
                                ["role 'Buyer' grounds no agent"]),
    "no-roles-at-all": (GROUNDING.replace("  roles: {Buyer: [robby]}\n", ""), 1, 1,
                        ["role 'Buyer' grounds no agent"]),
    "act-grounds-no-behavior": (GROUNDING.replace("GetGoods: [pick], ", ""), 3, "acts",
                                ["act 'GetGoods' grounds no behavior", "grounding.acts"]),
    "art-grounds-no-object-for-mustUse": (GROUNDING.replace("Goods: [battery], ", ""), 4, "arts",
                                          ["art 'Goods' grounds no object",
                                           "norm mustUse(Buyer, GetGoods, Goods)",
                                           "grounding.arts"]),
    "art-grounds-empty-list": (GROUNDING.replace("[battery]", "[]"), 4, "Goods: []",
                               ["art 'Goods' grounds no object"]),
    "duplicate-in-list": (GROUNDING.replace("[robby]", "[robby, robby]"), 2, "robby]",
                          ["duplicate 'robby' in grounding.roles.Buyer"]),
    "unknown-part": (GROUNDING.replace("  acts:", "  act:"), 3, "act:",
                     ["unknown key 'act' in grounding", "did you mean 'acts'?"]),
    "part-not-a-mapping": (GROUNDING.replace("{Buyer: [robby]}", "[Buyer, robby]"), 2, "[Buyer",
                           ["expected a mapping for grounding.roles, got a list"]),
    "missing-grounding-key": (GROUNDING.replace("grounding:", "grouding:"), 1, 1,
                              ["missing key 'grounding'", "expected grounding: {roles: ..."]),
}


@pytest.mark.parametrize("case", BAD_GROUNDINGS)
def test_bad_grounding_file(tmp_path, institution_and_domain, case):
    institution, domain = institution_and_domain
    text, line, at, fragments = BAD_GROUNDINGS[case]
    path = write(tmp_path, "shop.grounding.yaml", text)
    column = at if isinstance(at, int) else column_of(text, line, at)
    expect_error(lambda: load_grounding(path).masks(institution, domain), GroundingError, path,
                 line, column, *fragments)


def test_good_fixtures_load(tmp_path, institution_and_domain):
    """The bad cases above are one edit away from these, which load cleanly."""
    institution, domain = institution_and_domain
    masks = load_grounding(write(tmp_path, "g.yaml", GROUNDING)).masks(institution, domain)
    assert masks.role.tolist() == [[True, False], [False, False]]


def test_inadmissible_grounding_through_a_setting(tmp_path):
    setting = load_setting(write(tmp_path, "store.yaml", INSTITUTION),
                           write(tmp_path, "shop.domain.yaml", DOMAIN),
                           write(tmp_path, "g.yaml", GROUNDING.replace("[robby]", "[ann]")))
    path = tmp_path / "g.yaml"
    expect_error(lambda: setting.masks, GroundingError, path, 3,
                 column_of(GROUNDING, 3, "GetGoods"),
                 "agent 'ann' of role 'Buyer' cannot perform act 'GetGoods'")


def test_errors_in_a_combined_setting_file_point_into_it(tmp_path):
    text = INSTITUTION + DOMAIN.replace("can: {robby:", "can: {robot:") + GROUNDING
    path = write(tmp_path, "shop.setting.yaml", text)
    line = text.splitlines().index("can: {robot: [pick, transfer], ann: [wave]}") + 1
    expect_error(lambda: load_setting(path), DomainError, path, line,
                 column_of(text, line, "robot"), "unknown agent 'robot'", "did you mean 'robby'?")


def test_typo_in_a_combined_setting_file_suggests_any_section(tmp_path):
    text = INSTITUTION + DOMAIN + "behavoirs: [x]\n" + GROUNDING
    path = write(tmp_path, "shop.setting.yaml", text)
    line = text.splitlines().index("behavoirs: [x]") + 1
    expect_error(lambda: load_setting(path), SpecError, path, line, 1,
                 "unknown key 'behavoirs'", "did you mean 'behaviors'?")


# ---------------------------------------------------------------------------------------------
# trajectory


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


# ---------------------------------------------------------------------------------------------
# the same errors through `normrl verify`


def cli_error(capsys, argv: list[str]) -> str:
    """Run ``normrl`` in-process; it must exit 2 with exactly one line on stderr."""
    status = main(argv)
    captured = capsys.readouterr()
    assert status == 2, captured
    assert captured.out == ""
    lines = captured.err.splitlines()
    assert len(lines) == 1, captured.err
    assert "Traceback" not in captured.err
    return lines[0]


def settings_files(tmp_path: Path, institution: str = INSTITUTION, domain: str = DOMAIN,
                   grounding: str = GROUNDING, trajectory: str = GOOD_STEP + "\n") -> list[str]:
    return [str(write(tmp_path, name, text)) for name, text in (
        ("store.yaml", institution), ("shop.domain.yaml", domain),
        ("shop.grounding.yaml", grounding), ("run.jsonl", trajectory))]


def shop_trajectory(line: str) -> str:
    return '{"active": [["robby", "pick"]]}\n' + line + "\n"


# (files, which file is wrong, its line, the API call that must raise the same error)
CLI_CASES = {
    "institution-unknown-role": (dict(institution=institution_with_norm(
        "  - mustUse(Buyr, GetGoods, Goods)")), 0, 6, "did you mean 'Buyer'?"),
    "institution-yaml": (dict(institution=INSTITUTION.replace("[Buyer, Seller]", "[Buyer, Seller")),
                         0, 3, "YAML syntax error"),
    "domain-duplicate": (dict(domain=replace_line(DOMAIN, 2, "agents: [robby, robby]")), 1, 2,
                         "duplicate agent 'robby'"),
    "grounding-inadmissible": (dict(grounding=GROUNDING.replace("[robby]", "[ann]")), 2, 3,
                               "not admissible"),
    "grounding-unknown-object": (dict(grounding=GROUNDING.replace("[battery]", "[batery]")), 2, 4,
                                 "did you mean 'battery'?"),
    "trajectory-malformed": (dict(trajectory=shop_trajectory('{"active": [')), 3, 2,
                             "malformed JSON"),
    "trajectory-unknown-class": (dict(trajectory=shop_trajectory('{"activ": []}')), 3, 2,
                                 "unknown class 'activ'"),
    "trajectory-arity": (dict(trajectory=shop_trajectory('{"active": [["robby"]]}')), 3, 2,
                         "(2 names)"),
}


@pytest.mark.parametrize("case", CLI_CASES)
def test_cli_prints_one_line_naming_file_and_line(tmp_path, capsys, case):
    overrides, wrong, line, fragment = CLI_CASES[case]
    files = settings_files(tmp_path, **overrides)
    message = cli_error(capsys, ["verify", *files])
    assert message.startswith(f"normrl: error: {files[wrong]}:{line}:"), message
    assert fragment in message


def test_cli_line_is_the_api_error(tmp_path, capsys):
    files = settings_files(tmp_path, grounding=GROUNDING.replace("{Buyer:", "{Buyr:"))
    with pytest.raises(GroundingError) as info:
        load_setting(*files[:3]).masks  # noqa: B018 - the property checks admissibility
    assert cli_error(capsys, ["verify", *files]) == f"normrl: error: {info.value}"


def test_cli_missing_trajectory_file(tmp_path, capsys):
    files = settings_files(tmp_path)
    missing = str(tmp_path / "missing.jsonl")
    message = cli_error(capsys, ["verify", *files[:3], missing])
    assert message.startswith(f"normrl: error: {missing}: cannot read file")


def test_cli_trajectory_left_out(tmp_path, capsys):
    files = settings_files(tmp_path)
    message = cli_error(capsys, ["verify", *files[:3]])
    assert "no grounding among" in message
    assert f"the last file, {files[2]}, is read as the trajectory" in message


def test_cli_bad_input_in_a_subprocess_has_no_traceback(tmp_path):
    files = settings_files(tmp_path, institution=institution_with_norm(
        "  - mustUze(Buyer, GetGoods, Goods)"))
    result = subprocess.run([sys.executable, "-m", "normrl.cli", "verify", *files],
                            capture_output=True, text=True, timeout=120, check=False)
    assert result.returncode == 2, result.stderr
    assert result.stdout == ""
    assert result.stderr.splitlines() == [
        f"normrl: error: {files[0]}:6:5: unknown qualifier 'mustUze' (did you mean 'mustUse'?); "
        "expected one of at, before, equals, must, mustAt, mustNot, mustNotUse, mustUse, use"]


def test_cli_error_after_a_progress_bar_starts_on_a_clean_line(tmp_path, capsys):
    files = settings_files(tmp_path, trajectory=shop_trajectory('{"active": [["robby", "fly"]]}'))
    assert main(["verify", "--progress", *files]) == 2
    err = capsys.readouterr().err
    # the bar redraws with carriage returns; what is left visible must be the error alone
    visible = err.rsplit("\r", 1)[-1]
    assert visible.startswith(f"normrl: error: {files[3]}:2: unknown behavior \"fly\"")
    assert visible.count("\n") == 1 and visible.endswith("\n")
