"""Bad input through `normrl verify`: the loaders' errors as one line on stderr, exit 2."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from normrl.cli import main
from normrl.errors import GroundingError
from normrl.setting import load_setting

from .common import (DOMAIN, GOOD_STEP, GROUNDING, INSTITUTION, institution_with_norm,
                     replace_line, write)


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


# ---------------------------------------------------------------------------------------------
# exit codes that cannot be confused: 2 bad input, 3 a bug, for every subcommand

SUBCOMMANDS = [["verify", "a.yaml", "b.jsonl"], ["train", "--out", "x"], ["evaluate", "x.npz"],
               ["render", "Store3-v0", "--out", "x.gif"], ["reproduce", "exp1"],
               ["bench", "--quick"]]


def broken(*args, **kwargs):
    raise ZeroDivisionError("boom")


@pytest.mark.parametrize("argv", SUBCOMMANDS, ids=[a[0] for a in SUBCOMMANDS])
def test_internal_error_is_exit_3_and_one_line(monkeypatch, capsys, argv):
    monkeypatch.setattr("normrl.train.devices.request_host_devices", broken)
    monkeypatch.delenv("NORMRL_DEBUG", raising=False)
    assert main(argv) == 3
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("normrl: internal error (this is a bug in normrl")
    assert "ZeroDivisionError: boom" in err[0] and "--debug" in err[0]


@pytest.mark.parametrize("how", ["flag", "flag-after-subcommand", "environment"])
def test_debug_shows_the_traceback(monkeypatch, capsys, how):
    monkeypatch.setattr("normrl.train.devices.request_host_devices", broken)
    argv = ["verify", "a.yaml", "b.jsonl"]
    if how == "flag":
        argv = ["--debug", *argv]
    elif how == "flag-after-subcommand":
        argv = [argv[0], "--debug", *argv[1:]]
    else:
        monkeypatch.setenv("NORMRL_DEBUG", "1")
    assert main(argv) == 3
    err = capsys.readouterr().err
    assert "Traceback (most recent call last)" in err and "ZeroDivisionError: boom" in err


def test_an_institution_without_norms_is_bad_input_not_a_verdict(tmp_path, capsys):
    files = settings_files(tmp_path, institution=INSTITUTION.split("norms:")[0] + "norms: []\n")
    message = cli_error(capsys, ["verify", *files])
    assert message.startswith(f"normrl: error: {files[0]}:5:8: an institution needs at least "
                              "one norm")


def test_a_crash_in_a_subprocess_is_exit_3_without_traceback(tmp_path):
    """A real internal error, not a patched one: a handler that gets what it cannot take."""
    script = ("import sys, normrl.cli as c\n"
              "c._verify = lambda args: 1 / 0\n"  # stands for any bug in a handler
              "p = c.build_parser\n"
              "def build(only=None):\n"
              "    parser = p(only)\n"
              "    for sub in c._subparsers(parser):\n"
              "        sub.set_defaults(handler=c._verify)\n"
              "    return parser\n"
              "c.build_parser = build\n"
              "sys.exit(c.main(sys.argv[1:]))\n")
    result = subprocess.run([sys.executable, "-c", script, "verify", "a", "b"],
                            capture_output=True, text=True, timeout=120, check=False)
    assert result.returncode == 3, result.stderr
    assert "Traceback" not in result.stderr
    assert result.stderr.splitlines()[-1].startswith("normrl: internal error")
