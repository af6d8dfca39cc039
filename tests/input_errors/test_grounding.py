"""Bad input: a grounding file and a setting file."""

from __future__ import annotations

import pytest

from normrl.domain import load_domain
from normrl.errors import DomainError, GroundingError, SpecError
from normrl.grounding import load_grounding
from normrl.institution.loader import load_institution
from normrl.setting import load_setting

from .common import DOMAIN, GROUNDING, INSTITUTION, column_of, expect_error, write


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
    "misspelt-grounding-key": (GROUNDING.replace("grounding:", "grouding:"), 1, 1,
                               ["unknown key 'grouding'", "did you mean 'grounding'?"]),
    "missing-grounding-key": ("roles: {Buyer: [robby]}\n", 1, 1,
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


def test_inadmissible_grounding_is_refused_by_load_setting(tmp_path):
    files = (write(tmp_path, "store.yaml", INSTITUTION),
             write(tmp_path, "shop.domain.yaml", DOMAIN),
             write(tmp_path, "g.yaml", GROUNDING.replace("[robby]", "[ann]")))
    path = tmp_path / "g.yaml"
    expect_error(lambda: load_setting(*files), GroundingError, path, 3,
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


def test_unknown_top_level_key_in_a_grounding_file(tmp_path):
    text = GROUNDING + "grounding_typo: {}\n"
    path = write(tmp_path, "g.yaml", text)
    expect_error(lambda: load_grounding(path), GroundingError, path, 5, 1,
                 "unknown key 'grounding_typo'", "did you mean 'grounding'?")
