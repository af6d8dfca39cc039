"""``normrl reproduce``: train and evaluate the table's settings into ``OUT/<setting>/``, then
write ``OUT/REPORT.md`` and the figures.

Everything is written so that a killed reproduce picks up where it stopped: a setting with a
``summary.json`` is finished and skipped, one with only a checkpoint resumes from it, and an
evaluation is kept as long as the checkpoint it evaluated (by hash) and its budget are the same.
A finished setting whose configuration differs from the one asked for is refused rather than
silently mixed into the report.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from normrl._io import write_json_atomic
from normrl.errors import NormrlError
from normrl.experiments.report import write_report
from normrl.experiments.table import Setting, Training, ZeroShot, closure
from normrl.train.config import TrainConfig, with_preset
from normrl.train.run import run_training

if TYPE_CHECKING:
    from normrl.train.config import TrainConfig

CHECKPOINT = "checkpoint.npz"  # as normrl.train.run writes it (not imported: that loads JAX)
EVALUATION = "evaluation.json"
SOURCE = "source.json"
LOG_ROWS = 50  # metric rows a run should have at least, so short runs still draw curves

Action = Literal["train", "resume", "skip", "evaluate", "keep"]


@dataclass(frozen=True)
class Budget:
    preset: Literal["paper", "fast", "none"] = "paper"
    seeds: int = 10
    steps: int | None = None
    """Steps per trial for every setting (None: the paper's); caps B2's fine-tuning."""
    episodes: int = 100
    """Evaluation episodes per trial."""
    plan: int = 32
    """Evaluation episodes (all trials together) the exact planner solves for the optimum."""
    greedy: bool = False
    """Evaluate the argmax action instead of sampling, as in training."""
    overrides: tuple[tuple[str, Any], ...] = ()
    """TrainConfig fields set for every run over the preset (tests use tiny networks)."""

    def to_json(self) -> dict[str, Any]:
        return {**dataclasses.asdict(self), "overrides": dict(self.overrides)}


QUICK = Budget(preset="fast", seeds=2, steps=50_000, episodes=16, plan=4)


@dataclass(frozen=True)
class Done:
    setting: str
    action: Action


@dataclass
class Reproduce:
    out: Path
    budget: Budget
    progress: bool | None = None
    log: Callable[[str], None] = field(default=lambda line: print(line, file=sys.stderr,
                                                                  flush=True))

    def train_config(self, setting: Training) -> TrainConfig:
        source = str(self.out / setting.init_from / CHECKPOINT) if setting.init_from else ""
        explicit: dict[str, Any] = {
            "env": setting.env, "institution": setting.institution, "view": setting.view,
            "reward": setting.reward, "goods": setting.goods,
            "preset": setting.preset or self.budget.preset,
            "seeds": self.budget.seeds, "total_steps": setting.budget(self.budget.steps),
            "out": str(self.out / setting.name), "init_from": source}
        explicit.update(setting.config)
        explicit.update(self.budget.overrides)
        config = with_preset(TrainConfig(**explicit), set(explicit))
        if "log_every" not in explicit:
            config = dataclasses.replace(
                config, log_every=max(1, min(10, config.num_updates // LOG_ROWS)))
        return config.resolved().validate()

    def run(self, names: Sequence[str]) -> list[Done]:
        started = time.time()
        self.out.mkdir(parents=True, exist_ok=True)
        done: list[Done] = []
        completed = False
        try:
            for setting in closure(list(names)):
                if isinstance(setting, Training):
                    done.append(Done(setting.name, self._train(setting)))
                    done.append(Done(setting.name, self._evaluate(setting, setting.name)))
                else:
                    done.append(Done(setting.name, self._evaluate(setting, setting.source)))
            completed = True
        finally:  # an interrupted invocation's time still counts in the report's wall time
            self._record_session(names, started, done, completed)

        path = write_report(self.out)
        self.log(f"wrote {path}")
        return done

    def _train(self, setting: Training) -> Action:
        config = self.train_config(setting)
        directory = Path(config.out)
        summary, checkpoint = directory / "summary.json", directory / CHECKPOINT
        if setting.init_from and self._source_changed(directory, setting.init_from):
            self.log(f"[{setting.name}] its source {setting.init_from} changed: training again")
            shutil.rmtree(directory)
        if summary.exists():
            _check_same(config, json.loads(summary.read_text())["config"], directory)
            self.log(f"[{setting.name}] finished earlier: skipped")
            return "skip"
        if checkpoint.exists():
            # lazy: the normrl command starts without JAX
            from normrl.train.checkpoint import read_header

            _check_same(config, read_header(checkpoint)["config"], directory)
            self.log(f"[{setting.name}] resuming from its checkpoint")
            run_training(config, resume=True, progress=self.progress)
            return "resume"
        directory.mkdir(parents=True, exist_ok=True)
        if setting.init_from:
            write_json_atomic(directory / SOURCE, {
                "setting": setting.init_from, "checkpoint_sha256": self._sha(setting.init_from)})
        self.log(f"[{setting.name}] training {config.total_steps:,} steps x {config.seeds} "
                 f"seeds ({config.preset} preset)")
        result = run_training(config, progress=self.progress)
        self.log(f"[{setting.name}] final adherence {result.summary['final_adherence']}, "
                 f"{result.summary['wall_seconds']:.0f} s")
        return "train"

    def _evaluate(self, setting: Setting, source: str) -> Action:
        # lazy: the normrl command starts without JAX
        from normrl.experiments.evaluation import evaluate_trials

        directory = self.out / setting.name
        path = directory / EVALUATION
        checkpoint = self.out / source / CHECKPOINT
        plan = self.budget.plan
        if getattr(setting, "plan_every_episode", False):
            plan = self.budget.episodes * self.budget.seeds
        wanted = {"episodes": self.budget.episodes, "greedy": self.budget.greedy,
                  "plan": plan, "source": source}
        both = isinstance(setting, Training) and setting.shielded_evaluation
        if both:  # "evaluation" without the shield, "shielded" through it
            wanted["with_shield"] = True
        if path.exists():
            kept = json.loads(path.read_text())
            if ({k: kept.get(k) for k in wanted} == wanted
                    and kept["evaluation"]["checkpoint_sha256"] == self._sha(source)):
                return "keep"
        where = setting.env if isinstance(setting, ZeroShot) else None
        goods = setting.goods if isinstance(setting, ZeroShot) else None
        institution = setting.institution if isinstance(setting, ZeroShot) else None
        self.log(f"[{setting.name}] evaluating {source}'s policy "
                 f"({self.budget.episodes} episodes per trial)")
        start = time.perf_counter()
        def run(shield: bool):
            return evaluate_trials(checkpoint, env=where, institution=institution, goods=goods,
                                   episodes=self.budget.episodes, greedy=self.budget.greedy,
                                   plan=plan, shield=shield).to_json()

        evaluations = {"evaluation": run(False), **({"shielded": run(True)} if both else {})}
        directory.mkdir(parents=True, exist_ok=True)
        write_json_atomic(path, {**wanted, "seconds": time.perf_counter() - start,
                                 **evaluations})
        return "evaluate"

    def _sha(self, source: str) -> str:
        # lazy: the normrl command starts without JAX
        from normrl.experiments.evaluation import file_sha256

        return file_sha256(self.out / source / CHECKPOINT)

    def _source_changed(self, directory: Path, source: str) -> bool:
        recorded = directory / SOURCE
        if not recorded.exists():
            return False
        return json.loads(recorded.read_text())["checkpoint_sha256"] != self._sha(source)

    def _record_session(self, names: Sequence[str], started: float, done: list[Done],
                        completed: bool) -> None:
        path = self.out / "reproduce.json"
        sessions = json.loads(path.read_text())["sessions"] if path.exists() else []
        sessions.append({"selection": list(names), "budget": self.budget.to_json(),
                         "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(started)),
                         "wall_seconds": time.time() - started, "completed": completed,
                         "done": [dataclasses.asdict(d) for d in done]})
        write_json_atomic(path, {"sessions": sessions})


# fields that may differ between two runs of the same setting (where it is stored)
_IGNORED = {"out", "init_from"}


def _check_same(config: TrainConfig, stored: dict[str, Any], directory: Path) -> None:
    wanted = config.to_json()
    # a field added since the run was stored counts as its default, which that run used
    stored = {**type(config)().to_json(), **stored}
    for key in sorted(set(wanted) | set(stored)):
        if key not in _IGNORED and wanted.get(key) != stored.get(key):
            raise NormrlError(
                f"{directory} holds a run with {key} = {stored.get(key)!r} but this reproduce "
                f"asks for {wanted.get(key)!r}; repeat the earlier --preset/--seeds/--steps, or "
                "choose another --out")


def reproduce(names: Sequence[str], out: str | Path, budget: Budget = Budget(),
              progress: bool | None = None) -> list[Done]:
    """Run the named experiments or settings (and what they depend on) into ``out``."""
    return Reproduce(Path(out), budget, progress).run(names)
