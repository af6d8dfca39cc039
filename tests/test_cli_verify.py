"""``normrl verify``: the readable table, ``--json``, ``--finalise``, exit statuses, bad arguments.

The happy paths run the shipped Store example (institutions/ and examples/); the small
trajectories are written to ``tmp_path``.  Exit status: 0 adheres, 1 does not, 2 bad input.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from normrl.cli import main

ROOT = Path(__file__).resolve().parents[1]
INSTITUTIONS = ROOT / "institutions"
STORE = [str(INSTITUTIONS / name) for name in
         ("store.yaml", "store-3.domain.yaml", "store-3.grounding.yaml")]
STORE_BASIC = [str(INSTITUTIONS / name) for name in
               ("store-basic.yaml", "store-3.domain.yaml", "store-basic.grounding.yaml")]
ROBBY = str(ROOT / "examples" / "store-robby.jsonl")

GET, PAY = "mustUse(Buyer, GetGoods, Goods)", "mustAt(Buyer, Pay, PayPlace)"
GET_BEFORE_PAY = "before((Buyer, GetGoods, Goods), (Buyer, Pay, PayPlace))"
EXIT = "mustAt(Buyer, Exit, ExitPlace)"
PAY_BEFORE_EXIT = "before((Buyer, Pay, PayPlace), (Buyer, Exit, ExitPlace))"

FORWARD = {"active": [["robby", "forward"]]}
PICK = {"active": [["robby", "pick"]], "used": [["robby", "pick", "battery"]]}
PAY_AT_REGISTER = {"active": [["robby", "transfer"]], "used": [["robby", "transfer", "register"]],
                   "at": [["robby", "register"]]}


def trajectory(tmp_path: Path, *steps: dict) -> str:
    path = tmp_path / "run.jsonl"
    path.write_text("".join(json.dumps(step) + "\n" for step in steps), encoding="utf-8")
    return str(path)


def run(capsys, *argv: str) -> tuple[int, str]:
    """``normrl verify ARGV``: the exit status and stdout; stderr must stay empty."""
    status = main(["verify", *argv])
    captured = capsys.readouterr()
    assert captured.err == ""
    return status, captured.out


def run_json(capsys, *argv: str) -> tuple[int, dict]:
    status, out = run(capsys, "--json", *argv)
    assert out.count("\n") == 1  # one JSON document on one line
    return status, json.loads(out)


def norm(text: str, state: str, final: bool, changes: list) -> dict:
    return {"norm": text, "state": state, "final": final, "changes": changes}


def table_rows(out: str) -> tuple[list[list[str]], str]:
    """The table's cells (header first, the dashes dropped) and its last line."""
    lines = out.rstrip("\n").split("\n")
    assert set(lines[1]) <= {"-", " "}
    assert lines[-2] == ""
    return [re.split(r" {2,}", line.strip()) for line in [lines[0], *lines[2:-2]]], lines[-1]


# ---------------------------------------------------------------------------------------------
# the shipped example


def test_example_json_is_exactly_the_documented_shape(capsys):
    status, report = run_json(capsys, *STORE, ROBBY)
    assert status == 0
    assert report == {
        "adheres": True, "steps": 42,
        "norms": [norm(GET, "f", False, [[0, "n"], [17, "f"]]),
                  norm(PAY, "f", True, [[0, "n"], [30, "f"]]),
                  norm(GET_BEFORE_PAY, "f", False, [[0, "n"], [30, "f"]]),
                  norm(EXIT, "f", True, [[0, "n"], [41, "f"]]),
                  norm(PAY_BEFORE_EXIT, "f", False, [[0, "n"], [41, "f"]])]}
    assert list(report) == ["adheres", "steps", "norms"]
    assert [list(entry) for entry in report["norms"]] == [["norm", "state", "final", "changes"]] * 5


def test_example_table(capsys):
    status, out = run(capsys, *STORE, ROBBY)
    assert status == 0
    rows, verdict = table_rows(out)
    assert rows == [["norm", "state", "since step", "final"],
                    [GET, "fulfilled", "17", "no"],
                    [PAY, "fulfilled", "30", "yes"],
                    [GET_BEFORE_PAY, "fulfilled", "30", "no"],
                    [EXIT, "fulfilled", "41", "yes"],
                    [PAY_BEFORE_EXIT, "fulfilled", "41", "no"]]
    assert verdict == "42 steps: the trajectory adheres to the institution"


def test_example_still_adheres_when_finalised(capsys):
    status, report = run_json(capsys, "--finalise", "--no-progress", *STORE, ROBBY)
    assert status == 0 and report["adheres"]
    assert [entry["state"] for entry in report["norms"]] == ["f"] * 5


def test_one_setting_file_gives_the_same_report(tmp_path, capsys):
    setting = tmp_path / "store.setting.yaml"
    setting.write_text("\n".join(Path(path).read_text(encoding="utf-8") for path in STORE),
                       encoding="utf-8")
    assert run_json(capsys, str(setting), ROBBY) == run_json(capsys, *STORE, ROBBY)


# ---------------------------------------------------------------------------------------------
# small trajectories


def test_violating_trajectory(tmp_path, capsys):
    # paying before getting the goods violates before(...) at once, and for good
    path = trajectory(tmp_path, PAY_AT_REGISTER, FORWARD, PICK)
    status, report = run_json(capsys, *STORE_BASIC, path)
    assert status == 1
    assert report == {"adheres": False, "steps": 3,
                      "norms": [norm(GET, "f", False, [[0, "n"], [2, "f"]]),
                                norm(PAY, "f", True, [[0, "f"]]),
                                norm(GET_BEFORE_PAY, "v", True, [[0, "v"]])]}


def test_violating_trajectory_table(tmp_path, capsys):
    path = trajectory(tmp_path, PAY_AT_REGISTER, FORWARD, PICK)
    status, out = run(capsys, *STORE_BASIC, path)
    assert status == 1
    rows, verdict = table_rows(out)
    assert rows[1:] == [[GET, "fulfilled", "2", "no"], [PAY, "fulfilled", "0", "yes"],
                        [GET_BEFORE_PAY, "violated", "0", "yes"]]
    assert verdict == "3 steps: the trajectory does not adhere to the institution"


def test_finalise_turns_neutral_into_violated_at_the_last_step(tmp_path, capsys):
    path = trajectory(tmp_path, FORWARD, FORWARD, PICK)
    status, open_world = run_json(capsys, *STORE_BASIC, path)
    assert status == 1
    assert open_world["norms"] == [norm(GET, "f", False, [[0, "n"], [2, "f"]]),
                                   norm(PAY, "n", False, [[0, "n"]]),
                                   norm(GET_BEFORE_PAY, "n", False, [[0, "n"]])]
    status, closed_world = run_json(capsys, "--finalise", *STORE_BASIC, path)
    assert status == 1
    assert closed_world["norms"] == [norm(GET, "f", False, [[0, "n"], [2, "f"]]),
                                     norm(PAY, "v", True, [[0, "n"], [2, "v"]]),
                                     norm(GET_BEFORE_PAY, "v", True, [[0, "n"], [2, "v"]])]
    assert run_json(capsys, "--finalize", *STORE_BASIC, path) == (status, closed_world)


def test_finalise_table_shows_the_verdict_step(tmp_path, capsys):
    path = trajectory(tmp_path, FORWARD, FORWARD, PICK)
    _, out = run(capsys, "--finalise", *STORE_BASIC, path)
    rows, _ = table_rows(out)
    assert rows[2] == [PAY, "violated", "2", "yes"]


def test_empty_trajectory(tmp_path, capsys):
    path = trajectory(tmp_path)
    status, report = run_json(capsys, *STORE_BASIC, path)
    assert status == 1  # nothing was fulfilled
    assert report == {"adheres": False, "steps": 0,
                      "norms": [norm(text, "n", False, []) for text in (GET, PAY, GET_BEFORE_PAY)]}
    _, finalised = run_json(capsys, "--finalise", *STORE_BASIC, path)
    assert [(n["state"], n["final"]) for n in finalised["norms"]] == [("v", True)] * 3
    _, out = run(capsys, *STORE_BASIC, path)
    rows, verdict = table_rows(out)
    assert rows[1] == [GET, "neutral", "-", "no"]
    assert verdict == "0 steps: the trajectory does not adhere to the institution"


def test_blank_lines_are_not_steps(tmp_path, capsys):
    path = tmp_path / "run.jsonl"
    path.write_text(f"{json.dumps(PICK)}\n\n{json.dumps(PAY_AT_REGISTER)}\n\n", encoding="utf-8")
    status, report = run_json(capsys, *STORE_BASIC, str(path))
    assert status == 0 and report["steps"] == 2


# ---------------------------------------------------------------------------------------------
# bad arguments: exit 2, one line on stderr


def argument_error(capsys, argv: list[str]) -> str:
    """``normrl ARGV`` must exit 2 with one line on stderr and nothing on stdout."""
    with pytest.raises(SystemExit) as info:
        main(argv)
    captured = capsys.readouterr()
    assert info.value.code == 2
    assert captured.out == ""
    lines = captured.err.splitlines()
    assert len(lines) == 1, captured.err
    return lines[0]


def test_verify_without_files(capsys):
    line = argument_error(capsys, ["verify"])
    assert line == "normrl verify: error: the following arguments are required: FILE"


def test_unknown_flag(capsys):
    line = argument_error(capsys, ["verify", "--bogus", *STORE, ROBBY])
    assert line == "normrl: error: unrecognized arguments: --bogus"


def test_unknown_command(capsys):
    line = argument_error(capsys, ["check", *STORE, ROBBY])
    assert line.startswith("normrl: error: argument command: invalid choice: 'check'")


def test_no_command(capsys):
    line = argument_error(capsys, [])
    assert line == "normrl: error: the following arguments are required: command"


def bad_input(capsys, argv: list[str]) -> str:
    status = main(argv)
    captured = capsys.readouterr()
    assert status == 2 and captured.out == ""
    lines = captured.err.splitlines()
    assert len(lines) == 1, captured.err
    return lines[0]


def test_only_one_file(capsys):
    line = bad_input(capsys, ["verify", ROBBY])
    assert line == ("normrl: error: expected INSTITUTION DOMAIN GROUNDING TRAJECTORY or SETTING "
                    "TRAJECTORY, got 1 file")


def test_trajectory_forgotten(capsys):
    line = bad_input(capsys, ["verify", *STORE])
    assert line.startswith("normrl: error: no grounding among")
    assert "is read as the trajectory" in line


def test_one_file_too_many(capsys):
    line = bad_input(capsys, ["verify", STORE[0], *STORE, ROBBY])
    assert line.startswith(f"normrl: error: {STORE[0]}:1:1: a second institution")


def test_trajectory_given_first(capsys):
    line = bad_input(capsys, ["verify", ROBBY, *STORE])
    assert line.startswith(f"normrl: error: {ROBBY}:2:1: YAML syntax error")


def test_unknown_flag_from_the_shell():
    result = subprocess.run([sys.executable, "-m", "normrl.cli", "verify", "--jsn", *STORE, ROBBY],
                            capture_output=True, text=True, timeout=120, check=False)
    assert result.returncode == 2
    assert result.stdout == ""
    assert result.stderr == "normrl: error: unrecognized arguments: --jsn\n"


# ---------------------------------------------------------------------------------------------
# several trajectories: files, folders, globs; one line each, a summary, the worst exit status


def several(tmp_path: Path, **named: list[dict]) -> dict[str, str]:
    paths = {}
    for name, steps in named.items():
        path = tmp_path / f"{name}.jsonl"
        path.write_text("".join(json.dumps(s) + "\n" for s in steps), encoding="utf-8")
        paths[name] = str(path)
    return paths


def test_several_files_print_one_line_each_and_a_summary(tmp_path, capsys):
    paths = several(tmp_path, late=[PAY_AT_REGISTER, PICK], idle=[FORWARD])
    status, out = run(capsys, *STORE, ROBBY, paths["late"], paths["idle"])
    lines = out.splitlines()
    assert status == 1
    assert lines[0] == f"{ROBBY}: adheres (42 steps)"
    assert lines[1].startswith(f"{paths['late']}: does not adhere (2 steps): violated "
                               f"{GET_BEFORE_PAY} at step 0")
    assert lines[2].startswith(f"{paths['idle']}: does not adhere (1 step): neutral {GET}")
    assert lines[3] == "3 trajectories: 1 adhere, 2 do not adhere, 0 bad input"


def test_a_folder_and_a_glob(tmp_path, capsys):
    several(tmp_path, a=[FORWARD], b=[FORWARD])
    (tmp_path / "notes.txt").write_text("not a trajectory")
    status, out = run(capsys, *STORE, str(tmp_path))
    assert status == 1 and out.splitlines()[-1] == "2 trajectories: 0 adhere, 2 do not adhere, 0 bad input"
    status, out = run(capsys, *STORE, str(tmp_path / "a*.jsonl"))
    assert status == 1 and out.splitlines()[0].startswith(str(tmp_path / "a.jsonl"))
    assert out.splitlines()[-1] == "1 trajectory: 0 adhere, 1 do not adhere, 0 bad input"


def test_bad_input_among_several_is_one_line_and_exit_2(tmp_path, capsys):
    paths = several(tmp_path, good=[PICK, PAY_AT_REGISTER], bad=[{"active": [["robby", "fly"]]}])
    status, out = run(capsys, *STORE, ROBBY, paths["bad"], str(tmp_path / "none*.jsonl"),
                      paths["good"])
    lines = out.splitlines()
    assert status == 2
    assert lines[1].startswith(f"{paths['bad']}: error: {paths['bad']}:1:")
    assert "unknown behavior \"fly\"" in lines[1]
    assert lines[2] == f"{tmp_path / 'none*.jsonl'}: error: no file matches {tmp_path / 'none*.jsonl'}"
    assert lines[3].startswith(f"{paths['good']}: does not adhere")
    assert lines[-1] == "4 trajectories: 1 adhere, 1 do not adhere, 2 bad input"
    status, out = run(capsys, *STORE, ROBBY, str(tmp_path / "empty-folder*"))
    assert status == 2


def test_several_as_json(tmp_path, capsys):
    paths = several(tmp_path, idle=[FORWARD])
    status, report = run_json(capsys, *STORE, ROBBY, paths["idle"])
    assert status == 1
    assert (report["adheres"], report["does_not_adhere"], report["bad_input"]) == (1, 1, 0)
    assert [t["file"] for t in report["trajectories"]] == [ROBBY, paths["idle"]]
    assert report["trajectories"][0]["steps"] == 42 and report["trajectories"][0]["adheres"]


@pytest.mark.parametrize("backend", ["numpy", "jax"])
def test_both_backends_give_the_same_report(tmp_path, capsys, backend):
    paths = several(tmp_path, late=[PAY_AT_REGISTER, PICK, FORWARD, PICK])
    reports = {}
    for b in ("numpy", backend):
        status, reports[b] = run_json(capsys, "--backend", b, *STORE, ROBBY, paths["late"])
        assert status == 1
    assert reports["numpy"] == reports[backend]


def test_verify_does_not_import_jax():
    code = ("import sys\nfrom normrl.cli import main\n"
            f"status = main(['verify', *{STORE!r}, {ROBBY!r}])\n"
            "assert 'jax' not in sys.modules, 'JAX was imported'\nsys.exit(status)")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            timeout=120, check=False)
    assert result.returncode == 0, result.stderr
