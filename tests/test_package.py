"""Package-level promises: a cheap import, the registry, the console script."""

from __future__ import annotations

import subprocess
import sys

import pytest

import normrl
from normrl.errors import QualifierError


def test_import_does_not_pull_in_jax():
    code = "import sys, normrl; normrl.load_institution; print('jax' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_builtin_qualifiers_are_registered():
    assert set(normrl.registered_qualifiers()) >= {
        "must", "mustNot", "use", "mustUse", "at", "mustAt", "before", "equals"}


def test_registering_a_duplicate_name_is_refused(never_at):
    with pytest.raises(QualifierError, match="already registered"):
        normrl.register_qualifier(never_at)


def test_user_qualifier_is_usable_in_an_institution(never_at):
    inst = normrl.parse_institution(
        "institution: T\nroles: [Buyer]\nacts: [GetGoods]\narts: [PayPlace]\n"
        "norms:\n  - neverAt(Buyer, GetGoods, PayPlace)\n")
    assert str(inst.norms[0]) == "neverAt(Buyer, GetGoods, PayPlace)"


def test_qualifier_must_read_active():
    with pytest.raises(QualifierError, match="must read 'active'"):
        normrl.Qualifier("odd", 1, frozenset({"at"}), print, print, print, print)


def test_docs_show_the_example_qualifier(root):
    guide = (root / "docs" / "institutions.md").read_text()
    example = (root / "examples" / "never_at.py").read_text()
    # the guide quotes the qualifier's monitor from the example file verbatim
    start = example.index("def update")
    assert example[start:example.index("\n\n", start)] in guide


def test_console_script_help():
    out = subprocess.run([sys.executable, "-m", "normrl.cli", "verify", "--help"],
                         capture_output=True, text=True, check=True)
    assert "Exit status" in out.stdout


def test_verify_stays_the_function_after_its_module_is_imported():
    import normrl.verification  # noqa: F401 - importing the module must not shadow the function

    assert callable(normrl.verify)
