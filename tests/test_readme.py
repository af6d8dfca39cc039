"""The README's two commands are the ones CI runs."""

from __future__ import annotations

import re


def _commands(root):
    return re.findall(r"```bash\n(.+?)\n```", (root / "README.md").read_text())


def test_readme_opens_with_setup_and_test_commands(root):
    setup, tests = _commands(root)[:2]
    assert "pip install" in setup and "normrl train" in setup
    assert tests.endswith("python -m pytest -q")


def test_ci_runs_the_readme_test_command(root):
    test_command = _commands(root)[1]
    ci = (root / ".ci" / "run").read_text().splitlines()
    assert test_command in ci
