"""``normrl reproduce`` end to end on a budget smaller than --quick: it writes summaries,
evaluations, figures and REPORT.md, and a second run picks up only what is missing."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from normrl.errors import NormrlError
from normrl.experiments.report import write_report
from normrl.experiments.runner import Budget, Done, reproduce

# tiny networks, few environments, 100-step episodes: one compile dominates each setting
TINY = Budget(preset="fast", seeds=2, steps=2048, episodes=4, plan=2,
              overrides=(("num_envs", 8), ("num_steps", 32), ("minibatch_size", 128),
                         ("hidden", (16,)), ("max_steps", 100)))


@pytest.fixture(scope="module")
def first_run(tmp_path_factory) -> tuple[Path, list[Done]]:
    out = tmp_path_factory.mktemp("reproduce")
    return out, reproduce(["exp3-A"], out, TINY, progress=False)


@pytest.mark.slow
def test_first_run_writes_everything(first_run):
    out, done = first_run
    assert done == [Done("exp2-abstract", "train"), Done("exp2-abstract", "evaluate"),
                    Done("exp3-A", "evaluate")]
    summary = json.loads((out / "exp2-abstract" / "summary.json").read_text())
    assert len(summary["final_adherence"]) == 2 and summary["config"]["preset"] == "fast"
    assert summary["config"]["total_steps"] == 2048 and summary["config"]["view"] == "abstract"
    zero_shot = json.loads((out / "exp3-A" / "evaluation.json").read_text())
    assert zero_shot["source"] == "exp2-abstract"
    assert zero_shot["evaluation"]["goods"] == ["drill"]
    assert len(zero_shot["evaluation"]["trials"]) == 2
    assert (out / "figures" / "exp2.png").stat().st_size > 1000
    report = (out / "REPORT.md").read_text()
    assert "![Experiment 2: learning abstract policies](figures/exp2.png)" in report
    assert "| exp3-A | A: Goods = drill, zero-shot |" in report
    assert "| exp4-B-abstract |" in report and "not run" in report
    assert "## Criterion" in report


@pytest.mark.slow
def test_second_run_redoes_only_what_is_missing(first_run, tmp_path):
    out = tmp_path / "copy"
    shutil.copytree(first_run[0], out)
    (out / "exp2-abstract" / "summary.json").unlink()  # as if killed before the summary
    done = reproduce(["exp3-A"], out, TINY, progress=False)
    # resuming a finished run leaves its checkpoint as it was, so the evaluations are kept
    assert done == [Done("exp2-abstract", "resume"), Done("exp2-abstract", "keep"),
                    Done("exp3-A", "keep")]
    assert (out / "exp2-abstract" / "summary.json").exists()
    sessions = json.loads((out / "reproduce.json").read_text())["sessions"]
    assert len(sessions) == 2
    done = reproduce(["exp3-A"], out, TINY, progress=False)
    assert [d.action for d in done] == ["skip", "keep", "keep"]


def test_a_different_budget_is_refused(first_run):
    out = first_run[0]
    with pytest.raises(NormrlError, match="holds a run with seeds = 2 but this reproduce asks "
                                          "for 3"):
        reproduce(["exp2-abstract"], out, Budget(**{**TINY.__dict__, "seeds": 3}))


def test_a_run_stored_before_a_config_field_existed_is_resumed(first_run, tmp_path):
    out = tmp_path / "older"
    shutil.copytree(first_run[0], out)
    path = out / "exp2-abstract" / "summary.json"
    summary = json.loads(path.read_text())
    del summary["config"]["frame_stack"]  # as a run written before --frame-stack existed
    path.write_text(json.dumps(summary))
    done = reproduce(["exp2-abstract"], out, TINY, progress=False)
    assert [d.action for d in done] == ["skip", "keep"]


def test_report_verdicts(tmp_path):
    (tmp_path / "exp1").mkdir()
    (tmp_path / "exp1" / "summary.json").write_text(json.dumps(
        {"config": {"num_envs": 2, "max_steps": 10, "seeds": 2}}))
    # (seed, env_steps, adherence, episodes): the rows before 2 x 10 steps are biased (only
    # early-ending episodes have finished) and skipped; rates pool over >= 2 episodes
    rows = [(0, 10, 1.0, 1), (1, 10, 1.0, 1), (0, 20, 0.5, 2), (1, 20, 0.0, 2),
            (0, 30, 1.0, 1), (1, 30, 1.0, 1), (0, 40, 1.0, 1), (1, 40, 0.0, 1)]
    (tmp_path / "exp1" / "metrics.csv").write_text(
        "seed,env_steps,episode_return,adherence_rate,episodes\n"
        + "".join(f"{s},{t},{a},{a},{e}\n" for s, t, a, e in rows))
    trials = [{"adherence_rate": a, "mean_length": 20.0, "length_ratio": r,
               "norm_violation_rate": [0.0, 0.0, 0.0]} for a, r in ((0.97, 1.5), (0.1, None))]
    (tmp_path / "exp1" / "evaluation.json").write_text(json.dumps(
        {"evaluation": {"trials": trials, "mean_optimal_length": 12.0}}))
    report = write_report(tmp_path).read_text()
    row = next(line for line in report.splitlines() if line.startswith("| exp1 |"))
    # seed 0 pools to 0.5, (0.5 + 1) / 3, then 1.0 at step 40; seed 1 ends at 0.5
    assert "| Success | Success (1/2) | yes | 40 median (1/2) | 0.75 (0.50-1.00) |" in row
    assert "1.50 x (optimum 12.0 steps)" in row
    assert (tmp_path / "figures" / "exp1.png").exists()
    exp1 = report[report.index("## Experiment 1"):report.index("## Experiment 2")]
    assert "![Experiment 1: proof of concept](figures/exp1.png)" in exp1
    assert "- **Ours:** `exp1` Success (1/2) (agrees). Agrees with the paper in 1 of 1." in exp1


def test_report_is_for_a_reader_of_the_paper(tmp_path):
    from normrl.experiments.report import CRITERION
    from normrl.experiments.table import EXPERIMENTS

    report = write_report(tmp_path).read_text()
    headings = [line for line in report.splitlines() if line.startswith("## ")]
    assert headings == (["## Summary of results (the paper's table beside ours)",
                         "## Criterion"] + [f"## {e.title}" for e in EXPERIMENTS]
                        + ["## Experiment 5: multiple agents", "## Settings",
                           "## Per trial (the settings beyond the paper that are read trial "
                           "by trial)"])
    assert CRITERION.count(". ") == 2 and CRITERION.endswith(".")  # three sentences
    exp4 = report[report.index("## Experiment 4"):report.index("## Beyond the paper")]
    verdict = [line for line in exp4.splitlines() if line.startswith("- **")]
    assert [line.split(":**")[0] for line in verdict] == ["- **Setting", "- **Paper", "- **Ours"]
    assert "`exp4-B-abstract` not run" in verdict[2]
    assert "target" not in report.lower()


def test_report_safe_table_counts_violations_and_judges_a_shielded_setting_through_it(tmp_path):
    directory = tmp_path / "shield-restart"
    directory.mkdir()
    (directory / "summary.json").write_text(json.dumps(
        {"config": {"num_envs": 1, "max_steps": 10, "seeds": 2},
         "training_violations": [[0, 0, 0, 0, 0], [1, 0, 2, 0, 0]]}))
    # one row of 1,000 episodes per trial: both reach 90 %, only trial 0 reaches 99 %
    (directory / "metrics.csv").write_text(
        "seed,env_steps,episode_return,adherence_rate,episodes\n"
        "0,20,1,0.995,1000\n1,20,1,0.95,1000\n")

    def evaluation(adherence):
        return {"trials": [{"adherence_rate": a, "mean_length": 30.0, "length_ratio": 1.5,
                            "norm_violation_rate": [0.0] * 5} for a in adherence],
                "mean_optimal_length": 20.0}

    (directory / "evaluation.json").write_text(json.dumps(
        {"evaluation": evaluation([0.5, 0.2]), "shielded": evaluation([1.0, 0.95])}))
    report = write_report(tmp_path).read_text()
    row = next(line for line in report.splitlines() if line.startswith("| shield-restart |")
               and "violations" not in line and "**3**" in line)
    assert ("| **3** (0-3 per trial) | 20 median (2/2) | 20 median (1/2) | 0.97 (0.95-0.99) | "
            "0.35 (0.20-0.50) | 0.97 (0.95-1.00) |") in row
    assert "`shield-restart` Success (2/2)" in report  # judged through the shield it trained with
    assert "| safe-baseline | restart_after_violation, no shield (baseline) | not run |" in report
    assert "| shield-adherence-potential | adherence + shield + potential | not run |" in report


@pytest.mark.slow
def test_a_store_policy_is_evaluated_in_the_yard_and_listed_per_trial(first_run, tmp_path):
    """transfer-yard's evaluation: the store policy (here exp2-abstract's, of the same layout
    as transfer-source's) plays the yard with the yard's own grounding, and the report lists
    every trial with the aim. Training the varied store itself is tested in tests/envs."""
    from normrl.experiments.runner import Reproduce
    from normrl.experiments.table import BY_NAME

    out = tmp_path / "transfer"
    shutil.copytree(first_run[0], out)
    runner = Reproduce(out, Budget(**{**TINY.__dict__, "plan": 0}), progress=False)
    assert runner._evaluate(BY_NAME["transfer-yard"], "exp2-abstract") == "evaluate"
    evaluation = json.loads((out / "transfer-yard" / "evaluation.json").read_text())
    assert evaluation["evaluation"]["env"] == "FactoryYard-v0"
    assert evaluation["evaluation"]["goods"] == []  # the yard's default grounding (box1)
    trials = evaluation["evaluation"]["trials"]
    assert len(trials) == 2 and {"adherence_rate", "length_ratio"} <= set(trials[0])
    report = write_report(out).read_text()
    assert "| transfer-yard | 1 |" in report and "| transfer-yard-5 | - | not run |" in report
    met = sum(t["adherence_rate"] >= 0.8 for t in trials)
    assert f"≥ 0.80 in {met}/2 trials" in report


@pytest.mark.slow
def test_a_setting_judged_per_trial_plans_every_evaluation_episode(first_run, tmp_path):
    """The budget plans a few episodes in all; a setting whose length is read per trial has
    the planner solve all of them, and the report says how many each trial's ratio used."""
    import dataclasses

    from normrl.experiments.runner import Reproduce
    from normrl.experiments.table import BY_NAME

    out = tmp_path / "planned"
    shutil.copytree(first_run[0], out)
    runner = Reproduce(out, TINY, progress=False)
    setting = dataclasses.replace(BY_NAME["exp2-abstract"], plan_every_episode=True)
    assert runner._evaluate(setting, "exp2-abstract") == "evaluate"
    evaluation = json.loads((out / "exp2-abstract" / "evaluation.json").read_text())
    assert evaluation["plan"] == TINY.episodes * TINY.seeds != TINY.plan
    assert evaluation["evaluation"]["planned"] == TINY.episodes * TINY.seeds
    assert runner._evaluate(setting, "exp2-abstract") == "keep"
    assert runner._evaluate(BY_NAME["exp2-abstract"], "exp2-abstract") == "evaluate"
    evaluation = json.loads((out / "exp2-abstract" / "evaluation.json").read_text())
    assert evaluation["evaluation"]["planned"] == TINY.plan


def test_the_per_trial_table_says_how_many_episodes_each_ratio_planned(tmp_path):
    directory = tmp_path / "exp4-B-abstract-search"
    directory.mkdir()
    trials = [{"adherence_rate": 1.0, "mean_length": 30.0, "length_ratio": ratio,
               "norm_violation_rate": [0.0] * 5} for ratio in (1.4, 1.6)]
    (directory / "evaluation.json").write_text(json.dumps(
        {"evaluation": {"trials": trials, "planned": 200, "mean_optimal_length": 21.0}}))
    rows = [line for line in write_report(tmp_path).read_text().splitlines()
            if line.startswith("| exp4-B-abstract-search | ")][1:]  # after the setting's row
    assert "| 1.40 (100 planned) | 1.13 (bound 1.244) |" in rows[0]
    assert "| 1.60 (100 planned) |" in rows[1]


def test_a_figure_with_too_few_points_says_so(tmp_path, monkeypatch):
    import normrl.experiments.report

    drawn = {}
    monkeypatch.setattr(normrl.experiments.report, "plot_runs",
                        lambda runs, path, title="", note="": drawn.setdefault(title, note))
    (tmp_path / "exp1").mkdir()
    (tmp_path / "exp1" / "summary.json").write_text(json.dumps(
        {"config": {"num_envs": 2, "max_steps": 10, "seeds": 1}}))
    (tmp_path / "exp1" / "metrics.csv").write_text(
        "seed,env_steps,episode_return,adherence_rate,episodes\n0,10,0.0,0.0,0\n")
    write_report(tmp_path)
    assert list(drawn) == ["Experiment 1: proof of concept"]  # the only experiment run
    assert drawn["Experiment 1: proof of concept"].startswith("too few points")
