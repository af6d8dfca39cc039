"""What the bad-input tests share: small good files, and the helper that checks an error.

Each case goes through the real loaders (files written to ``tmp_path``), checks the
exception type and its ``path``/``line``/``column``, and the words that say what was
expected; ``test_cli.py`` checks that ``normrl verify`` prints the same error as one line
on stderr with exit status 2.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from normrl.errors import NormrlError

ROOT = Path(__file__).resolve().parents[2]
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


def institution_with_norm(norm_line: str) -> str:
    """The institution with its first norm (line 6) replaced by ``norm_line``."""
    lines = INSTITUTION.splitlines()
    lines[5] = norm_line
    return "\n".join(lines) + "\n"


def replace_line(text: str, line: int, new: str) -> str:
    lines = text.splitlines()
    lines[line - 1] = new
    return "\n".join(lines) + "\n"
