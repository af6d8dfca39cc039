"""``OUT/REPORT.md``, for a reader of the paper: its summary table beside ours, the criterion,
per experiment a figure and a three-line verdict, then every setting's numbers; all read back
from what ``OUT`` holds (so a report can be rewritten at any time, and settings not run yet
show as such). Experiment 5 (two agents, ``OUT/exp5/`` as
:func:`normrl.experiments.exp5.run_exp5` writes it) has a row and a figure of its own: it is
trained by independent PPO, outside the settings table."""

from __future__ import annotations

import json
import statistics
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from normrl.errors import NormrlError
from normrl.experiments.curves import (
    exp5_curves,
    exp5_trials,
    final,
    plot_exp5,
    pool_trials,
    read_rows,
    trial_curves,
)
from normrl.experiments.market import MARKET_SETTINGS, PAPER_SETTING
from normrl.experiments.table import (
    EXPERIMENTS,
    SETTINGS,
    SUMMARY_COLUMNS,
    SUMMARY_ROWS,
    AIMS,
    LENGTH_BOUNDS,
    SAFE,
    Experiment,
    Setting,
    Training,
)
from normrl.plots import plot_runs
from normrl.train.metrics import POOLED_EPISODES_99, steps_to

SUCCESS_ADHERENCE = 0.9
CRITERION = (
    f"A trial succeeds when at least {SUCCESS_ADHERENCE:.0%} of its final policy's evaluation "
    "episodes adhere (fresh seeded episodes, actions sampled as in training; zero-shot settings "
    "run the source's policies unchanged, and settings trained with the shield act through it), "
    "or, for Exp 5, which has no separate evaluation, when "
    f"its final joint training adherence rate is at least {SUCCESS_ADHERENCE:.0%}. A setting is "
    "a **Success** when at least half of its trials succeed (k/n counts them), else **Failed**, "
    "and 'agrees' compares that with the paper's verdict as read from its text and summary "
    "table. Training curves and steps to 90% count only from num_envs x max_steps steps on, "
    "before which the only finished episodes are the early-ending (with the adherence reward, "
    "adherent) ones, and episode length is divided by the exact planner's shortest adherent "
    "episode (for Exp 5 by the buyer's alone, a lower bound).")
EXP5_TITLE = "Experiment 5: multiple agents"
EXP5_PAPER = ("both agents learn their normative policies and converge to near-optimal ones; "
              "the buyer, with more norms, collects more reward")


class _Verdict:
    """The report's rule, from ``successes`` (trials at ≥ SUCCESS_ADHERENCE, trials): a
    setting succeeds when at least half its trials do."""

    not_run = "not run"

    @property
    def successes(self) -> tuple[int, int] | None:
        raise NotImplementedError

    @property
    def success(self) -> bool | None:
        counts = self.successes
        return None if counts is None else 2 * counts[0] >= counts[1]

    def verdict(self) -> str:
        counts = self.successes
        if counts is None:
            return self.not_run
        return f"{'Success' if self.success else 'Failed'} ({counts[0]}/{counts[1]})"


@dataclass(frozen=True)
class Result(_Verdict):
    setting: Setting
    summary: dict[str, Any] | None
    evaluation: dict[str, Any] | None
    curves: list[list[dict[str, float]]]
    """Per trial, the pooled training adherence (:mod:`normrl.experiments.curves`)."""

    @property
    def deployed_key(self) -> str:
        """The evaluation that decides: through the shield for a setting trained with it."""
        shielded = isinstance(self.setting, Training) and self.setting.shield
        return "shielded" if shielded and "shielded" in (self.evaluation or {}) else "evaluation"

    @property
    def deployed(self) -> dict[str, Any] | None:
        return None if self.evaluation is None else self.evaluation[self.deployed_key]

    @property
    def successes(self) -> tuple[int, int] | None:
        if self.deployed is None:
            return None
        trials = self.deployed["trials"]
        return sum(t["adherence_rate"] >= SUCCESS_ADHERENCE for t in trials), len(trials)



@dataclass(frozen=True)
class Exp5Result(_Verdict):
    """``OUT/exp5``: the summary and per-chunk curves of
    :func:`normrl.experiments.exp5.run_exp5`."""

    not_run = "not run (`normrl reproduce exp5`)"

    summary: dict[str, Any] | None
    curves: dict[str, Any] | None

    @property
    def trials(self) -> list[dict[str, Any]]:
        if self.summary is None or self.curves is None:
            return []
        return exp5_trials(self.curves, self.summary["config"])

    @property
    def successes(self) -> tuple[int, int] | None:
        trials = self.trials
        if not trials:
            return None
        return sum(t["final_adherence"] >= SUCCESS_ADHERENCE for t in trials), len(trials)



def load_exp5(out: Path, name: str = PAPER_SETTING) -> Exp5Result:
    return Exp5Result(_read(out / name / "summary.json"), exp5_curves(out / name))


def _read(path: Path) -> dict[str, Any] | None:
    return json.loads(path.read_text()) if path.exists() else None


def load_results(out: Path) -> dict[str, Result]:
    results = {}
    for s in SETTINGS:
        summary = _read(out / s.name / "summary.json")
        rows = read_rows(out / s.name) if summary else []
        results[s.name] = Result(s, summary, _read(out / s.name / "evaluation.json"),
                                 pool_trials(rows, summary))
    return results


def _millions(steps: float) -> str:
    if steps >= 1e6:
        return f"{steps / 1e6:.2f}M"
    return f"{steps / 1e3:.0f}k" if steps >= 1e3 else f"{steps:.0f}"


def _steps_to_90(result: Result) -> str:
    if result.summary is None:
        return "-"
    return _reached(result.curves, 0.9)


def _spread(values: list[float]) -> str:
    if not values:
        return "-"
    if len(values) == 1:
        return f"{values[0]:.2f}"
    return f"{statistics.mean(values):.2f} ({min(values):.2f}-{max(values):.2f})"


def _length_ratio(result: Result, key: str = "evaluation") -> str:
    if result.evaluation is None or key not in result.evaluation:
        return "-"
    evaluation = result.evaluation[key]
    ratios = [t["length_ratio"] for t in evaluation["trials"] if t["length_ratio"] is not None]
    if not ratios:
        return "no adherent planned episode"
    optimum = evaluation["mean_optimal_length"]
    return f"{_spread(ratios)} x (optimum {optimum:.1f} steps)"


def _agrees(result: Result) -> str:
    if result.setting.paper.success is None or result.success is None:
        return "n/a" if result.setting.paper.success is None else "-"
    return "yes" if result.setting.paper.success == result.success else "**no**"


def _summary_table(results: dict[str, Result], exp5: Exp5Result) -> list[str]:
    lines = ["| | " + " | ".join(c.capitalize().replace("Exp", "Exp ") for c in SUMMARY_COLUMNS)
             + " |", "|---" * (len(SUMMARY_COLUMNS) + 1) + "|"]
    for row, cells in SUMMARY_ROWS:
        entries = []
        for column in SUMMARY_COLUMNS:
            if column not in cells:
                entries.append("-")
                continue
            paper, names = cells[column]
            ours = "; ".join(f"{n}: {results[n].verdict()}" for n in names)
            if column == "exp5":  # not a setting of the table: its own runner and files
                ours = f"exp5: {exp5.verdict()}"
            entries.append(f"paper: {paper}<br>ours: {ours}")
        lines.append(f"| {row} | " + " | ".join(entries) + " |")
    return lines


def _settings_table(results: dict[str, Result]) -> list[str]:
    header = ("| setting | what | paper found | paper | ours | agrees | steps to 90% (trials) | "
              "final training adherence | evaluated adherence | episode length / optimum |")
    lines = [header, "|---" * 10 + "|"]
    for result in results.values():
        s = result.setting
        trained = [f for f in map(final, result.curves) if f is not None]
        evaluated = ([t["adherence_rate"] for t in result.deployed["trials"]]
                     if result.deployed else [])
        paper = {True: "Success", False: "Failed", None: "-"}[s.paper.success]
        lines.append(f"| {s.name} | {s.label} | {s.paper.text} | {paper} | {result.verdict()} | "
                     f"{_agrees(result)} | {_steps_to_90(result)} | {_spread(trained)} | "
                     f"{_spread(evaluated)} | {_length_ratio(result, result.deployed_key)} |")
    return lines


def _reached(curves: list[list[dict[str, float]]], threshold: float) -> str:
    reached_all = [steps_to(c, threshold) for c in curves]
    reached = [s for s in reached_all if s is not None]
    if not reached:
        return f"never (0/{len(reached_all)})"
    return f"{_millions(statistics.median(reached))} median ({len(reached)}/{len(reached_all)})"


def _evaluated(result: Result, key: str) -> str:
    if result.evaluation is None or key not in result.evaluation:
        return "-"
    return _spread([t["adherence_rate"] for t in result.evaluation[key]["trials"]])


def _violations(summary: dict[str, Any]) -> str:
    """Violations committed in training: all trials together, and the trials' range."""
    per_trial = [sum(counts) for counts in summary.get("training_violations", [])]
    if not per_trial:
        return "-"
    return f"**{sum(per_trial):,}** ({min(per_trial):,}-{max(per_trial):,} per trial)"


def _safe_table(out: Path, results: dict[str, Result]) -> list[str]:
    """The safe-exploration figures of the settings of :data:`SAFE`: violations committed in
    training, steps to 90 % and 99 % (pooled over 1,000 episodes, as ``steps_to_99``),
    evaluated adherence and length without and with the shield."""
    header = ("| setting | what | violations in training (all trials) | steps to 90 % | "
              "steps to 99 % | final training adherence | evaluated adherence, no shield | "
              "with the shield | length / optimum, no shield | with the shield |")
    lines = ["", header, "|---" * 10 + "|"]
    for name in SAFE.settings:
        result = results[name]
        if result.summary is None:
            lines.append(f"| {name} | {result.setting.label} | not run |" + " - |" * 7)
            continue
        pooled = pool_trials(read_rows(out / name), result.summary, enough=POOLED_EPISODES_99)
        trained = [f for f in map(final, result.curves) if f is not None]
        lines.append(
            f"| {name} | {result.setting.label} | {_violations(result.summary)} | "
            f"{_reached(result.curves, 0.9)} | {_reached(pooled, 0.99)} | {_spread(trained)} | "
            f"{_evaluated(result, 'evaluation')} | {_evaluated(result, 'shielded')} | "
            f"{_length_ratio(result)} | {_length_ratio(result, 'shielded')} |")
    return lines


def _exp5_row(exp5: Exp5Result, name: str = PAPER_SETTING) -> str:
    """The settings table's row for Exp 5 (no evaluation: training adherence decides)."""
    trials = exp5.trials
    reached = [t["steps_to_90"] for t in trials]
    hit = [r for r in reached if r is not None]
    steps = ("-" if not trials else f"never (0/{len(trials)})" if not hit else
             f"{_millions(statistics.median(hit))} median ({len(hit)}/{len(trials)})")
    agrees = "-" if exp5.success is None else "yes" if exp5.success else "**no**"
    return (f"| {name} | {MARKET_SETTINGS[name].label} | {EXP5_PAPER} | Success | {exp5.verdict()} | {agrees} | "
            f"{steps} | {_spread([t['final_adherence'] for t in trials])} | - (training only) "
            f"| {_exp5_length(exp5)} |")


def _exp5_length(exp5: Exp5Result) -> str:
    bound = (exp5.summary or {}).get("buyer_alone_optimum")
    if not exp5.trials or not bound:
        return "-"
    ratios = [t["final_length"] / bound for t in exp5.trials]
    return f"{_spread(ratios)} x (lower bound: buyer alone, {bound:.1f} steps)"


def _exp5_reward(exp5: Exp5Result) -> str:
    config = (exp5.summary or {}).get("config", {})
    return str(config.get("reward", "restart_after_violation"))


def _exp5_lines(out: Path, exp5: Exp5Result) -> list[str]:
    lines = ["", f"## {EXP5_TITLE}", ""]
    ours = f"`exp5` {exp5.verdict()}"
    if exp5.summary is not None and exp5.curves is not None:
        if exp5.success is not None:
            ours += " (agrees)" if exp5.success else " (**disagrees**)"
        returns = exp5.summary.get("final_return", {})
        if returns:
            shown = ", ".join(f"{agent} {value:.2f}" for agent, value in returns.items())
            ours += f"; final cumulative reward (mean of seeds): {shown}"
        ours += f"; episode length {_exp5_length(exp5)}"
        (out / "figures").mkdir(exist_ok=True)
        try:
            plot_exp5(exp5.curves, out / "figures" / "exp5.png", EXP5_TITLE)
            lines += [f"![{EXP5_TITLE}](figures/exp5.png)", ""]
        except NormrlError:  # matplotlib is optional: the verdict still stands
            pass
    setting = ("Robby (Buyer) and Kobby (Seller) in the market (the store's norms plus "
               "mustAt(Seller, ReceivePayment, PayPlace) and equals(Pay, ReceivePayment)), one "
               f"policy each by independent PPO, abstract view, {_exp5_reward(exp5)} shaping")
    return lines + _verdict_lines(setting, EXP5_PAPER, ours + ".")


def _beyond_exp5_lines(name: str, result: Exp5Result) -> list[str]:
    """A market setting beyond the paper: its changes, verdict and final adherence per trial."""
    if result.summary is None or result.curves is None:
        return []
    finals = " ".join(f"{t['final_adherence']:.3f}" for t in result.trials)
    return [f"- **Beyond the paper:** `{name}`, {MARKET_SETTINGS[name].summary}: "
            f"{result.verdict()}; final joint adherence per trial {finals}; episode length "
            f"{_exp5_length(result)}."]


def _verdict_lines(setting: str, paper: str, ours: str) -> list[str]:
    """The three-line verdict of an experiment."""
    return [f"- **Setting:** {setting.rstrip('.')}.", f"- **Paper:** {paper}.",
            f"- **Ours:** {ours}"]


def _ours(experiment: Experiment, results: dict[str, Result]) -> str:
    """Each setting's verdict, whether it agrees with the paper, and the tally."""
    parts, agreed, compared = [], 0, 0
    for name in experiment.settings:
        result = results[name]
        agrees = _agrees(result)
        suffix = {"yes": " (agrees)", "**no**": " (**disagrees**)"}.get(agrees, "")
        parts.append(f"`{name}` {result.verdict()}{suffix}")
        if suffix:
            compared += 1
            agreed += agrees == "yes"
    tally = f" Agrees with the paper in {agreed} of {compared}." if compared else ""
    return "; ".join(parts) + "." + tally


MIN_POINTS = 2  # a curve needs two points to show a trend


def _figures(out: Path, results: dict[str, Result]) -> dict[str, Path]:
    """A figure per experiment with a training setting run. One whose curves have fewer
    than MIN_POINTS pooled points (a tiny budget: few finished episodes) says so on its
    face rather than being dropped."""
    figures = {}
    (out / "figures").mkdir(exist_ok=True)
    for experiment in EXPERIMENTS:
        runs, ran, points = {}, [], []
        for name in experiment.plotted:
            summary = results[name].summary
            if summary is None:
                continue
            ran.append(name)
            curves = trial_curves(out / name, summary, unbiased=False)
            points += [len(c) for c in curves]
            rows = [r for c in curves for r in c]
            if rows:
                runs[name] = rows
        if not ran:
            continue
        note = ""
        if not points or min(points) < MIN_POINTS:
            note = (f"too few points to draw a curve: {min(points, default=0)} pooled "
                    f"point(s) in the sparsest trial of {', '.join(ran)} (each point pools at "
                    "least num_envs finished episodes); train longer for a curve")
        figures[experiment.name] = plot_runs(runs, out / "figures" / f"{experiment.name}.png",
                                             experiment.title, note=note)
    return figures


def _budget_lines(out: Path, results: dict[str, Result]) -> list[str]:
    session = _read(out / "reproduce.json") or {"sessions": []}
    sessions = session["sessions"]
    trained = [r.summary for r in results.values() if r.summary is not None]
    lines = []
    if sessions:
        budget = sessions[-1]["budget"]
        steps = budget["steps"] or "the paper's (4M; 200k fine-tuning for exp3-B2)"
        lines.append(f"Budget (last run): preset `{budget['preset']}`, {budget['seeds']} seeds "
                     f"per setting, steps per trial: {steps}; evaluation: {budget['episodes']} "
                     f"episodes per trial, {'greedy' if budget['greedy'] else 'sampled'} "
                     f"actions, planner on {budget['plan']} episodes per setting (on every "
                     "episode for a setting whose length is judged per trial).")
        wall = sum(s["wall_seconds"] for s in sessions)
        lines.append(f"Wall time: {wall / 60:.1f} min over {len(sessions)} reproduce "
                     f"invocation(s) (training {sum(s['wall_seconds'] for s in trained) / 60:.1f}"
                     " min of it).")
    rates = [s["env_steps_per_second"] for s in trained if s.get("env_steps_per_second")]
    if rates:
        lines.append(f"Training throughput: {min(rates):,.0f}-{max(rates):,.0f} env-steps/s "
                     "per setting (all seeds together, after compilation).")
    return lines


PER_TRIAL_EXPERIMENTS = ("transfer", "exp4-short")
"""Experiments whose targets are read per trial: the report lists every trial."""


def _per_trial_lines(results: dict[str, Result]) -> list[str]:
    lines = ["", "## Per trial (the settings beyond the paper that are read trial by trial)", "",
             "| setting | trial | evaluated adherence | episode length / optimum | "
             "length / exact lower bound | final training adherence | steps to 99% | aim |",
             "|---" * 8 + "|"]
    for experiment in EXPERIMENTS:
        if experiment.name not in PER_TRIAL_EXPERIMENTS:
            continue
        for name in experiment.settings:
            result = results[name]
            if result.evaluation is None:
                lines.append(f"| {name} | - | {result.not_run} | | | | | |")
                continue
            summary = result.summary or {}
            finals = summary.get("final_adherence", [])
            reached = summary.get("steps_to_99", [])
            bound, aim = LENGTH_BOUNDS.get(name), AIMS.get(name)
            evaluated = result.evaluation["evaluation"]
            trials = evaluated["trials"]
            planned = evaluated.get("planned", 0) // max(1, len(trials))
            met = sum(t["adherence_rate"] >= aim for t in trials) if aim else 0
            for i, trial in enumerate(trials):
                ratio = trial["length_ratio"]
                cells = [f"{trial['adherence_rate']:.3f}",
                         "-" if ratio is None else f"{ratio:.2f} ({planned} planned)",
                         "-" if ratio is None or bound is None else
                         f"{ratio / bound:.2f} (bound {bound})",
                         f"{finals[i]:.3f}" if i < len(finals) else "-",
                         ("never" if reached[i] is None else _millions(reached[i]))
                         if i < len(reached) else "-",
                         f"≥ {aim:.2f} in {met}/{len(trials)} trials" if aim and i == 0 else ""]
                lines.append(f"| {name} | {i} | " + " | ".join(cells) + " |")
    return lines


def write_report(out: str | Path) -> Path:
    out = Path(out)
    results = load_results(out)
    exp5 = load_exp5(out)
    figures = _figures(out, results)
    lines = ["# normrl reproduce: the paper's experiments", ""]
    lines += _budget_lines(out, results)
    lines += ["", "## Summary of results (the paper's table beside ours)", ""]
    lines += _summary_table(results, exp5) + ["", "## Criterion", "", CRITERION]
    for experiment in EXPERIMENTS:
        lines += ["", f"## {experiment.title}", ""]
        if experiment.name in figures:
            lines += [f"![{experiment.title}](figures/{experiment.name}.png)", ""]
        lines += _verdict_lines(experiment.description, experiment.paper,
                                _ours(experiment, results))
        if experiment is SAFE:
            lines += _safe_table(out, results)
    beyond = {name: load_exp5(out, name) for name in MARKET_SETTINGS if name != PAPER_SETTING}
    lines += _exp5_lines(out, exp5)
    for name, result in beyond.items():
        lines += _beyond_exp5_lines(name, result)
    lines += ["", "## Settings", ""] + _settings_table(results) + [_exp5_row(exp5)]
    lines += [_exp5_row(result, name) for name, result in beyond.items()
              if result.summary is not None]
    lines += _per_trial_lines(results)
    path = out / "REPORT.md"
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text("\n".join(lines) + "\n")
    tmp.replace(path)
    return path
