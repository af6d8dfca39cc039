"""Bad input: an institution file."""

from __future__ import annotations

import pytest

from normrl._yaml import NAME_RULE
from normrl.errors import SpecError
from normrl.institution.loader import load_institution

from .common import INSTITUTION, column_of, expect_error, institution_with_norm, replace_line, write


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


def test_an_institution_without_norms_is_refused(tmp_path):
    text = INSTITUTION.split("norms:")[0] + "norms: []\n"
    path = write(tmp_path, "store.yaml", text)
    expect_error(lambda: load_institution(path), SpecError, path, 5, 8,
                 "an institution needs at least one norm")


def test_non_ascii_names_can_be_named_by_norms(tmp_path):
    text = ("institution: Laden\nroles: [Käufer]\nacts: [Zahlen]\narts: [Kasse]\n"
            "norms: ['mustAt(Käufer, Zahlen, Kasse)']\n")
    institution = load_institution(write(tmp_path, "laden.yaml", text))
    assert [str(norm) for norm in institution.norms] == ["mustAt(Käufer, Zahlen, Kasse)"]


@pytest.mark.parametrize(("norm", "word"), [("mustUse(1Buyer, GetGoods, Goods)", "1Buyer"),
                                            ("mustUse(_Buyer, GetGoods, Goods)", "_Buyer")])
def test_a_name_the_lists_refuse_is_refused_in_a_norm_too(tmp_path, norm, word):
    text = institution_with_norm(f"  - {norm}")
    path = write(tmp_path, "store.yaml", text)
    error = expect_error(lambda: load_institution(path), SpecError, path, 6,
                         column_of(text, 6, word), f"'{word}' is not a valid name")
    listed = write(tmp_path, "listed.yaml", replace_line(INSTITUTION, 2, f"roles: [{word}]"))
    with pytest.raises(SpecError) as info:
        load_institution(listed)
    assert NAME_RULE in error.message and NAME_RULE in info.value.message
