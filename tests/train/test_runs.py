"""Runs that survive: another run's checkpoint, a moved or copied run, damaged or missing
metrics, two runs at once, an unusable --out, a kill between checkpoints, TensorBoard after
a resume. Every case is a real (tiny) training run; they share one compiled program."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

from normrl._io import LOCK, DirectoryLock
from normrl.cli import main
from normrl.errors import NormrlError, NormrlWarning
from normrl.train import ppo
from normrl.train.checkpoint import CheckpointError, read_header
from normrl.train.config import TrainConfig
from normrl.train.evaluate import load_policy
from normrl.train.metrics import read_metrics
from normrl.train.run import CHECKPOINT, run_training
from normrl.train.tensorboard import read_scalars

UPDATES = 4
TINY = TrainConfig(env="Store3-v0", preset="none", num_envs=8, num_steps=16, minibatch_size=64,
                   hidden=(8,), epochs=1, total_steps=UPDATES * 8 * 16, log_every=1,
                   checkpoint_every=2, seeds=2).validate()


def tiny(out: Path, **changes) -> TrainConfig:
    return TrainConfig(**{**TINY.__dict__, "out": str(out), **changes})


def killed_at(update: int):
    """A train_chunk that raises as the chunk leading to ``update`` starts (a kill there)."""
    calls, real = {"n": 0}, ppo.train_chunk_vmapped

    def chunk(*args):
        calls["n"] += 1
        if calls["n"] == update:
            raise KeyboardInterrupt
        return real(*args)
    return chunk


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A finished run, and one killed after its checkpoint at update 2 with row 3 logged."""
    root = tmp_path_factory.mktemp("runs")
    run_training(tiny(root / "finished"), progress=False)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(ppo, "train_chunk_vmapped", killed_at(4))
        with pytest.raises(KeyboardInterrupt):
            run_training(tiny(root / "killed"), progress=False)
    return root


def copy(runs: Path, name: str, tmp_path: Path) -> Path:
    target = tmp_path / name
    shutil.copytree(runs / name, target)
    return target


def snapshot(directory: Path) -> dict[str, bytes]:
    return {str(p.relative_to(directory)): p.read_bytes()
            for p in sorted(directory.rglob("*")) if p.is_file()}


def test_killed_run_left_rows_past_its_checkpoint(runs):
    assert read_header(runs / "killed" / CHECKPOINT)["updates"] == 2
    assert max(r["update"] for r in read_metrics(runs / "killed" / "metrics.csv")) == 3
    assert not (runs / "killed" / LOCK).exists()  # an interrupted run lets its lock go


def test_another_runs_checkpoint_is_refused_and_nothing_changes(runs, tmp_path, capsys):
    out = copy(runs, "killed", tmp_path)
    config = json.loads((out / "config.json").read_text())
    config["hidden"] = [64, 64]  # the run in this directory is a 64-unit one
    (out / "config.json").write_text(json.dumps(config))
    before = snapshot(out)
    with pytest.raises(CheckpointError, match=r"hidden: checkpoint \[8\], config.json \[64, 64\]"):
        run_training(tiny(out), resume=True, progress=False)
    with pytest.raises(CheckpointError, match="not of the run in its directory"):
        load_policy(out / CHECKPOINT)
    assert main(["evaluate", str(out / CHECKPOINT)]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and "hidden: checkpoint [8], config.json [64, 64]" in err[0]
    assert snapshot(out) == before


def test_moved_run_resumes_where_it_is(runs, tmp_path):
    out = copy(runs, "killed", tmp_path)
    source = snapshot(runs / "killed")
    result = run_training(TrainConfig(out=str(out)), resume=True, progress=False)
    assert result.summary["config"]["out"] == str(out)
    assert read_header(out / CHECKPOINT)["config"]["out"] == str(out)
    assert json.loads((out / "config.json").read_text())["out"] == str(out)
    updates = [(r["seed"], r["update"]) for r in read_metrics(out / "metrics.csv")]
    assert updates == [(s, u) for u in range(1, UPDATES + 1) for s in (0, 1)]
    assert snapshot(runs / "killed") == source  # the source of the copy is untouched


@pytest.mark.slow  # the artifacts compile the greedy policy's episode too
def test_moved_run_resumes_and_writes_its_artifacts_where_it_is(runs, tmp_path, capfd):
    pytest.importorskip("matplotlib")
    out = tmp_path / "moved"
    shutil.move(str(copy(runs, "killed", tmp_path)), str(out))
    assert main(["train", "--resume", "--out", str(out), "--no-progress"]) == 0
    assert f"wrote {out}/" in capfd.readouterr().out
    assert (out / "curve.png").is_file() and (out / "episode.gif").is_file()
    assert not (runs / "killed" / "curve.png").exists()


def test_resumed_tensorboard_has_each_step_once(runs, tmp_path):
    out = copy(runs, "killed", tmp_path)
    run_training(TrainConfig(out=str(out)), resume=True, progress=False)
    for seed in (0, 1):
        steps = [step for path in sorted((out / "tensorboard" / f"seed_{seed}").iterdir())
                 for step, tag, _ in read_scalars(path) if tag == "Norms/Adherence Rate"]
        assert sorted(steps) == [u * TINY.batch_size for u in range(1, UPDATES + 1)]


def test_damaged_metrics_rows_are_dropped_with_a_warning(runs, tmp_path):
    out = copy(runs, "killed", tmp_path)
    lines = (out / "metrics.csv").read_text().splitlines(keepends=True)
    lines[2] = lines[2].replace(",", ",oops,", 1)  # a malformed row before the checkpoint
    text = "".join(lines) + lines[-1][: len(lines[-1]) // 2]  # a half-written last row
    (out / "metrics.csv").write_text(text)
    with pytest.warns(NormrlWarning) as caught:
        run_training(TrainConfig(out=str(out)), resume=True, progress=False)
    messages = [str(w.message) for w in caught]
    assert any("line 3 has" in m and "dropped" in m for m in messages), messages
    assert any(f"line {len(lines) + 1} is half-written" in m for m in messages), messages
    rows = read_metrics(out / "metrics.csv")  # what the run wrote reads back clean
    assert len(rows) == 2 * UPDATES - 1  # all but the malformed row


def test_missing_metrics_is_refused_and_nothing_changes(runs, tmp_path):
    out = copy(runs, "killed", tmp_path)
    (out / "metrics.csv").unlink()
    before = snapshot(out)
    with pytest.raises(NormrlError, match="metrics.csv: missing; --resume needs the metrics"):
        run_training(TrainConfig(out=str(out)), resume=True, progress=False)
    assert snapshot(out) == before


def test_a_second_run_into_the_same_out_is_refused(runs, tmp_path):
    out = tmp_path / "busy"
    out.mkdir()
    holder = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        (out / LOCK).write_text(json.dumps({"pid": holder.pid, "host": os.uname().nodename}))
        with pytest.raises(NormrlError, match=f"in use by another training run \\(PID "
                                              f"{holder.pid}\\)"):
            run_training(tiny(out), progress=False)
        assert list(out.iterdir()) == [out / LOCK]  # nothing written beside the lock
    finally:
        holder.kill()
        holder.wait()


def test_a_stale_lock_is_taken_over(runs, tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)
    out = copy(runs, "killed", tmp_path)
    (out / LOCK).write_text(json.dumps({"pid": int(dead.stdout), "host": os.uname().nodename}))
    run_training(TrainConfig(out=str(out)), resume=True, progress=False)
    assert read_header(out / CHECKPOINT)["updates"] == UPDATES
    assert not (out / LOCK).exists()


def test_lock_refuses_while_held_and_frees_on_release(tmp_path):
    with DirectoryLock(tmp_path):
        with pytest.raises(NormrlError, match=f"PID {os.getpid()}"):
            DirectoryLock(tmp_path).acquire()
    with DirectoryLock(tmp_path):
        pass


@pytest.mark.parametrize("where", ["file", "under-file"])
def test_unusable_out_is_one_line(tmp_path, capsys, where):
    plain = tmp_path / "plain"
    plain.write_text("x")
    out = plain if where == "file" else plain / "run"
    assert main(["train", "--out", str(out), "--no-artifacts"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and "a file, not a directory" in err[0], err


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into any directory")
def test_unwritable_out_is_one_line(tmp_path, capsys):
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    assert main(["train", "--out", str(locked / "run"), "--no-artifacts"]) == 2
    assert len(capsys.readouterr().err.splitlines()) == 1


def test_a_kill_between_update_checkpoints_keeps_the_timed_one(runs, tmp_path):
    out = tmp_path / "timed"
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(ppo, "train_chunk_vmapped", killed_at(2))
        with pytest.raises(KeyboardInterrupt):
            # --checkpoint-every 2 saves nothing before the kill; the time limit saves update 1
            run_training(tiny(out), progress=False, checkpoint_seconds=1e-9)
    assert read_header(out / CHECKPOINT)["updates"] == 1
    finished = run_training(TrainConfig(out=str(out)), resume=True, progress=False)
    whole = json.loads((runs / "finished" / "summary.json").read_text())
    assert finished.summary["final_adherence"] == whole["final_adherence"]
    # the violations committed before the kill come back from the checkpoint
    assert finished.summary["training_violations"] == whole["training_violations"]


def test_the_summary_counts_the_violations_committed_in_training(runs):
    counts = json.loads((runs / "finished" / "summary.json").read_text())["training_violations"]
    norms = len(json.loads((runs / "finished" / "summary.json").read_text())["norms"])
    assert len(counts) == TINY.seeds and all(len(trial) == norms for trial in counts)
    assert sum(map(sum, counts)) > 0  # an untrained policy in the store breaks norms


def test_resume_without_a_checkpoint_creates_nothing(tmp_path):
    out = tmp_path / "nothing-here"
    with pytest.raises(NormrlError, match="no checkpoint.npz to resume from"):
        run_training(TrainConfig(out=str(out)), resume=True, progress=False)
    assert not out.exists()


def test_read_metrics_drops_a_malformed_row(tmp_path):
    path = tmp_path / "metrics.csv"
    path.write_text("seed,update,env_steps\n0,1,128\n0,x,256\n0,3,384\n")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        rows = read_metrics(path)
    assert [r["update"] for r in rows] == [1.0, 3.0]
    assert [str(w.message) for w in caught] == [
        f"{path}: line 3 has 'x' for update, not a number; dropped"]
