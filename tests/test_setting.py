"""One setting file may hold all three sections, flat or nested."""

from __future__ import annotations

from normrl import load_setting

NESTED = """\
institution:
  name: Store
  roles: [Buyer]
  acts: [GetGoods]
  arts: [Goods]
  norms:
    - mustUse(Buyer, GetGoods, Goods)
domain:
  name: shop
  agents: [robby]
  behaviors: [pick]
  objects: [battery]
  can: {robby: [pick]}
grounding:
  roles: {Buyer: [robby]}
  acts: {GetGoods: [pick]}
  arts: {Goods: [battery]}
"""


def test_nested_sections_with_name_keys(tmp_path):
    path = tmp_path / "setting.yaml"
    path.write_text(NESTED)
    setting = load_setting(path)
    assert setting.institution.name == "Store"
    assert setting.domain.name == "shop"
    assert setting.masks.target[0].tolist() == [True]


def test_flat_sections_in_one_file(tmp_path):
    flat = NESTED.replace("institution:\n  name: Store\n", "institution: Store\n")
    flat = flat.replace("domain:\n  name: shop\n", "domain: shop\n")
    flat = "\n".join(line[2:] if line.startswith("  ") and not line.startswith("  roles: {")
                     and not line.startswith("  acts: {") and not line.startswith("  arts: {")
                     else line for line in flat.splitlines())
    path = tmp_path / "flat.yaml"
    path.write_text(flat + "\n")
    setting = load_setting(path)
    assert (setting.institution.name, setting.domain.name) == ("Store", "shop")
