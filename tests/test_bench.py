"""``normrl bench``: each section through its real code path on tiny sizes, the JSON shape
the issue fixes, sections that cannot run, and the command line."""

from __future__ import annotations

import json
import math
import re

import pytest

from normrl.bench import BenchSizes, run_bench
from normrl.bench.cli import format_table
from normrl.cli import main

TINY = BenchSizes(monitor_envs=64, monitor_steps=40, repeats=1, cost_envs=32,
                  cost_lengths=(10, 20), cost_rounds=1, reelay_steps=5000, env_envs=16,
                  env_steps=5, quick=True)


@pytest.fixture(scope="module")
def monitor_figures():
    return run_bench(TINY, ("monitor",), log=lambda line: None)


def test_monitor_section_has_the_issue_keys(monitor_figures):
    machine = monitor_figures["machine"]
    assert machine["cpus"] >= 1 and machine["device"] == "cpu" and machine["jax"]
    monitor = monitor_figures["monitor"]
    assert "error" not in monitor, monitor.get("error")
    assert monitor["norm_updates_per_s"] > 0
    # a marginal cost of a tiny loop is timing noise (it can come out negative): only its shape
    assert monitor["cost_ratio_T20_vs_T10"] == monitor["cost_ratio"]
    assert math.isfinite(monitor["cost_ratio"])
    # the cost loop ran in a child process pinned to one core, and came back as plain data
    cost = monitor["details"]["cost"]
    assert cost["monitor_equals_reference"] and [r["T"] for r in cost["rows"]] == [10, 20]
    json.dumps(monitor_figures)


def test_reelay_agrees_with_the_monitor_on_every_step(monitor_figures):
    pytest.importorskip("reelay")
    reelay = monitor_figures["monitor"]["details"]["reelay"]
    # versus_reelay raises if any step's verdict differs; the walk does violate `before`
    assert reelay["steps"] == 5000 and reelay["violated_from_step"] is not None
    assert monitor_figures["monitor"]["reelay_events_per_s"] > 0
    assert monitor_figures["monitor"]["ratio_vs_reelay"] > 0


def test_missing_reelay_is_said_not_guessed(monkeypatch):
    import builtins

    from normrl.bench.monitor import versus_reelay

    real_import = builtins.__import__

    def no_reelay(name, *args, **kwargs):
        if name == "reelay":
            raise ImportError("No module named 'reelay'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_reelay)
    assert "normrl[bench]" in versus_reelay(steps=10)["skipped"]


def test_env_section_measures_a_wrapped_world_beside_the_world_and_the_market(monkeypatch):
    """Both ways the section measures, on the cheapest world of each (the full bench runs
    every world of ``SETUPS`` the same way; compiling them all here would cost a minute)."""
    from normrl.bench import envs

    kept = {"store3", "market"}
    monkeypatch.setattr(envs, "SETUPS", tuple(s for s in envs.SETUPS if s[0] in kept))
    env = run_bench(TINY, ("env",), log=lambda line: None)["env"]
    assert set(env["runs"]) == kept
    for key in kept:
        assert env[f"{key}_steps_per_s"] > 0
    assert env["store3_world_steps_per_s"] > 0 and env["store3_wrapped_over_world"] > 0
    assert env["runs"]["market"]["agents"] == 2
    assert env["plain_raw_steps_per_s"] > 0 and env["plain_wrapped_steps_per_s"] > 0


def test_table_says_why_a_section_did_not_run():
    figures = {"sb3": {"skipped": "Stable-Baselines3 is not installed"},
               "train": {"error": "RuntimeError: boom"},
               "monitor": {"norm_updates_per_s": 5e7, "cost_ratio": 1.3,
                           "reelay_events_per_s": None, "ratio_vs_reelay": None,
                           "reelay_skipped": "reelay is not installed"}}
    table = format_table(figures)
    assert "Stable-Baselines3 is not installed" in table and "RuntimeError: boom" in table
    assert "50.0M" in table and "met" in table
    cost_line = next(line for line in table.splitlines() if "cost per step" in line)
    assert cost_line.endswith("missed")
    reelay_lines = [line for line in table.splitlines() if "reelay" in line]
    assert len(reelay_lines) == 2
    assert all(line.endswith("reelay is not installed") for line in reelay_lines)


def test_table_says_why_the_trial_per_core_figures_are_missing():
    figures = {"train": {"fast_env_steps_per_s": 1.5e5,
                         "all_cores_skipped": "1 cpu device; ask for more"}}
    lines = [line for line in format_table(figures).splitlines() if "trial per core" in line]
    assert len(lines) == 2 and all(line.endswith("1 cpu device; ask for more") for line in lines)


def test_table_says_which_figures_quick_leaves_out():
    figures = {"train": {"fast_env_steps_per_s": 1.5e5, "paper_float32_env_steps_per_s": None,
                         "market_ippo_env_steps_per_s": None,
                         "market_ippo_shield_over_plain": None,
                         "quick_skipped": "not measured with --quick"}}
    table = format_table(figures).splitlines()
    left_out = [line for line in table if line.endswith("not measured with --quick")]
    assert len(left_out) == 3
    assert any("float32" in line for line in left_out)
    assert sum("IPPO" in line for line in left_out) == 2


def test_unknown_section_is_refused():
    with pytest.raises(ValueError, match="unknown bench section"):
        run_bench(TINY, ("gpu",))
    with pytest.raises(SystemExit) as exit_info:
        main(["bench", "--only", "gpu"])
    assert exit_info.value.code == 2


def test_cli_writes_the_table_and_json(tmp_path, capsys, monkeypatch):
    import normrl.bench

    monkeypatch.setattr(normrl.bench, "QUICK", TINY)
    out = tmp_path / "bench.json"
    assert main(["bench", "--quick", "--only", "monitor", "--json", str(out)]) == 0
    table = capsys.readouterr().out
    assert "norm updates/s" in table and "section" in table
    figures = json.loads(out.read_text())
    assert figures["sizes"]["monitor_envs"] == 64 and figures["monitor"]["norm_updates_per_s"] > 0
    assert not list(tmp_path.glob("*.tmp"))


def test_the_monitor_reference_check_is_computed(monkeypatch):
    """A monitor whose step forgets its new state disagrees with the reference on the benched
    frames, and the cost section says so (the walk alone goes through ``Monitor.run``)."""
    from normrl.bench.cost import cost_vs_length
    from normrl.monitor import Monitor

    real_step, lines = Monitor.step, []

    def forgetful_step(self, state, frame):
        _, ns, final = real_step(self, state, frame)
        return state, ns, final

    monkeypatch.setattr(Monitor, "step", forgetful_step)
    cost = cost_vs_length(envs=4, lengths=(10, 20), rounds=1, log=lines.append)
    assert cost["monitor_equals_reference"] is False
    assert any("DISAGREES with the reference on the benched frames" in line for line in lines)


def counting_env_steps(monkeypatch):
    """Record every chunk the bench runs, and count its env steps from the episodes: the
    lengths of those that ended in the chunk plus the growth of the running ones."""
    import jax
    import numpy as np

    from normrl.train import ppo

    real, counted = ppo.train_chunk_vmapped, []

    def recording(trainer, runners, updates, mesh=None):
        before = np.asarray(jax.device_get(runners.env_state.episode_length)).sum()
        runners, metrics = real(trainer, runners, updates, mesh)
        metrics = jax.device_get(metrics)
        ended = (np.asarray(metrics["episodes"]) * np.asarray(metrics["episode_length"])).sum()
        after = np.asarray(jax.device_get(runners.env_state.episode_length)).sum()
        counted.append(int(round(float(ended + after - before))))
        return runners, metrics

    monkeypatch.setattr(ppo, "train_chunk_vmapped", recording)
    return counted


@pytest.mark.parametrize("env_id,multi_agent", [("Store3-v0", False), ("Market-v0", True)])
def test_training_throughput_counts_env_steps(env_id, multi_agent, monkeypatch):
    from normrl.bench.train import EXP5_SETTING, preset_throughput

    counted = counting_env_steps(monkeypatch)
    extra = EXP5_SETTING if multi_agent else {}
    run = preset_throughput("fast", env_id, chunks=2, updates_per_chunk=1,
                            multi_agent=multi_agent, num_envs=8, num_steps=8,
                            minibatch_size=32, hidden=(8,), **extra)
    assert len(counted) == 3  # the compiling chunk, then the two timed ones
    assert run["timed_env_steps"] == sum(counted[1:]) and run["env_steps_per_s"] > 0
    assert run["env_steps_per_s"] == pytest.approx(counted[1] / min(run["chunk_seconds"]))
    assert run["agents"] == (2 if multi_agent else 1)
    # FLOPs per env step grow with the agents: each has its own network
    assert run["flops_per_env_step"] > 0
    assert run["precision"] in ("float32", "bfloat16")  # auto, resolved for this machine


def test_training_throughput_counts_every_trial(monkeypatch):
    from normrl.bench.train import preset_throughput

    counted = counting_env_steps(monkeypatch)
    run = preset_throughput("fast", chunks=1, updates_per_chunk=1, seeds=2, num_envs=8,
                            num_steps=8, minibatch_size=32, hidden=(8,))
    assert run["timed_env_steps"] == counted[1] == 2 * 8 * 8 and run["seeds"] == 2
    assert run["devices"] == 1  # this test process has one CPU device


def test_training_throughput_keeps_an_explicit_precision_and_matmul_rates():
    from normrl.bench.train import matmul_gflops, preset_throughput

    run = preset_throughput("fast", chunks=1, updates_per_chunk=1, num_envs=8, num_steps=8,
                            minibatch_size=32, hidden=(8,), precision="float32")
    assert run["precision"] == "float32"
    for dtype in ("float32", "bfloat16"):
        assert matmul_gflops(size=64, repeats=1, rounds=1, dtype=dtype) > 0


def test_sb3_throughput_runs_through_the_gymnasium_adapter():
    pytest.importorskip("stable_baselines3")
    from normrl.bench.sb3 import sb3_ppo

    run = sb3_ppo(steps=64, num_envs=2, n_steps=32)
    assert run["env_steps"] >= 64 and run["env_steps_per_s"] > 0


def test_sb3_steps_to_adherence_reports_its_curve():
    pytest.importorskip("stable_baselines3")
    from normrl.bench.sb3 import sb3_steps_to_adherence

    run = sb3_steps_to_adherence(max_steps=256, num_envs=2, n_steps=32, window=2,
                                 log=lambda line: None)
    assert run["env_steps"] >= 256 and len(run["rollouts"]) >= 4
    assert all(steps > 0 for steps, _, _ in run["rollouts"])
    assert run["steps_to_threshold"] is None or run["steps_to_threshold"] <= run["env_steps"]


def test_a_failing_section_exits_with_the_internal_error_status(monkeypatch, capsys):
    import normrl.bench as bench
    from normrl.errors import EXIT_INTERNAL_ERROR

    def boom(sizes, log):
        raise RuntimeError("boom")

    monkeypatch.setitem(bench._RUNNERS, "env", boom)
    assert main(["bench", "--quick", "--only", "env"]) == EXIT_INTERNAL_ERROR
    assert "RuntimeError: boom" in capsys.readouterr().out


def test_a_before_after_child_runs_in_the_tree_it_is_given(tmp_path):
    from pathlib import Path

    from normrl.bench.common import in_tree

    src = str(Path(__file__).resolve().parents[1] / "src")
    found = in_tree(src, "import json, normrl; print('noise'); "
                         "print(json.dumps({'file': normrl.__file__}))")
    assert found["file"].startswith(src)
    with pytest.raises(RuntimeError, match=re.escape(f"in {tmp_path} failed (exit 1)")):
        in_tree(str(tmp_path), "import sys; sys.exit(1)")
