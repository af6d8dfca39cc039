"""Experiment 5 in REPORT.md: its row in the paper's summary table and in the settings
table, by the report's criterion (final joint adherence, episode length against the
buyer-alone bound), and its figure; from written files, from the CLI, and from a tiny run."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from normrl.experiments.report import write_report

ROW = "| exp5 | buyer and seller, two policies |"
FIGURE = "![Experiment 5: multiple agents](figures/exp5.png)"


def fake_exp5(out: Path, final_adherence=(0.95, 0.4), name: str = "exp5") -> None:
    """``OUT/<name>`` as run_exp5 writes it: 3 chunks, 2 seeds, 2 agents."""
    (out / name).mkdir(parents=True)
    first, second = final_adherence
    curves = {"env_steps": [1000, 2000, 3000], "agents": ["robby", "kobby"],
              "episode_return": [[[0.1, 0.0], [0.1, 0.0]], [[1.0, 0.5], [0.5, 0.2]],
                                 [[1.7, 1.3], [0.9, 0.6]]],
              "adherence_rate": [[1.0, 1.0], [0.92, 0.3], [first, second]],
              "episode_length": [[50.0, 50.0], [30.0, 45.0], [20.0, 40.0]]}
    # num_envs x max_steps = 1500: the first chunk (biased towards 1) does not count
    summary = {"final_adherence_rate": (first + second) / 2, "final_episode_length": 30.0,
               "final_return": {"robby": 1.3, "kobby": 0.95}, "buyer_alone_optimum": 10.0,
               "config": {"num_envs": 3, "max_steps": 500, "seeds": 2}}
    (out / name / "curves.json").write_text(json.dumps(curves))
    (out / name / "summary.json").write_text(json.dumps(summary))


def test_exp5_row_and_figure(tmp_path):
    fake_exp5(tmp_path)
    report = write_report(tmp_path).read_text()
    summary_row = next(line for line in report.splitlines()
                       if line.startswith("| Abstract learning (shaping) |"))
    assert "paper: Success (multiple agents)<br>ours: exp5: Success (1/2)" in summary_row
    row = next(line for line in report.splitlines() if line.startswith(ROW))
    # seed 0 reaches 90% at 2000 steps (1000 is before the unbiased start), seed 1 never
    assert "| Success | Success (1/2) | yes | 2k median (1/2) | 0.68 (0.40-0.95) |" in row
    assert "3.00 (2.00-4.00) x (lower bound: buyer alone, 10.0 steps)" in row
    assert FIGURE in report and "robby 1.30, kobby 0.95" in report
    assert (tmp_path / "figures" / "exp5.png").stat().st_size > 1000


def test_exp5_tuned_has_its_own_row_and_verdict(tmp_path):
    fake_exp5(tmp_path)
    assert "exp5-tuned" not in write_report(tmp_path).read_text()  # not run: no row
    fake_exp5(tmp_path, final_adherence=(0.95, 0.92), name="exp5-tuned")
    report = write_report(tmp_path).read_text()
    row = next(line for line in report.splitlines() if line.startswith("| exp5-tuned |"))
    assert "one shared policy" in row and "Success (2/2)" in row
    assert next(line for line in report.splitlines() if line.startswith(ROW))  # exp5's own
    assert "`exp5-tuned`, one network shared by both robots" in report
    assert "final joint adherence per trial 0.950 0.920;" in report


def test_exp5_failed_and_not_run(tmp_path):
    assert "ours: exp5: not run (`normrl reproduce exp5`)" in write_report(tmp_path).read_text()
    fake_exp5(tmp_path / "failed", final_adherence=(0.5, 0.4))
    row = next(line for line in write_report(tmp_path / "failed").read_text().splitlines()
               if line.startswith(ROW))
    assert "| Success | Failed (0/2) | **no** |" in row


@pytest.mark.slow  # one compile of the two-agent training program (~60 s on 2 cores)
def test_reproduce_exp5_alone_trains_and_writes_the_report(tmp_path, capsys):
    """``normrl reproduce exp5`` on a tiny budget: the real run_exp5 (one update of the fast
    preset per trial, in the 13-item market), its files, and the report built from them."""
    from normrl.cli import main

    assert main(["reproduce", "exp5", "--preset", "fast", "--seeds", "2", "--steps", "8192",
                 "--out", str(tmp_path)]) == 0
    assert "exp5 written to" in capsys.readouterr().out
    summary = json.loads((tmp_path / "exp5" / "summary.json").read_text())
    curves = json.loads((tmp_path / "exp5" / "curves.json").read_text())
    assert summary["config"]["seeds"] == 2 and summary["items"] == 13
    assert summary["config"]["reward"] == "restart_after_violation"
    assert curves["agents"] == ["robby", "kobby"] and curves["env_steps"] == [8192]
    assert len(curves["adherence_rate"][0]) == 2  # [chunks, seeds]
    assert summary["buyer_alone_optimum"] >= 3  # pick, reach the register, pay
    report = (tmp_path / "REPORT.md").read_text()
    row = next(line for line in report.splitlines() if line.startswith(ROW))
    assert "lower bound: buyer alone" in row
    assert FIGURE in report and (tmp_path / "figures" / "exp5.png").stat().st_size > 1000
