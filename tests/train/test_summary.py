"""The summary's adherence milestones: 90 % in one row, 99 % over at least 1,000 episodes."""

from __future__ import annotations

from normrl.train.cli import format_summary
from normrl.train.metrics import POOLED_EPISODES_99, pooled, steps_to
from normrl.train.run import steps_to_threshold


def rows(seed, *episodes_and_rates):
    return [{"seed": seed, "env_steps": 100 * (i + 1), "episodes": e, "adherence_rate": a,
             "episode_return": 1.0} for i, (e, a) in enumerate(episodes_and_rates)]


def steps_to_99(log, seed, episodes=POOLED_EPISODES_99):
    return steps_to(pooled(log, seed, episodes), 0.99)  # as run_training's summary computes it


def test_99_percent_counts_only_over_a_thousand_pooled_episodes():
    log = rows(0, (600, 1.0), (600, 0.99), (600, 0.985)) + rows(1, (500, 0.99), (500, 0.97),
                                                                 (500, 0.99))
    # seed 0: the first row alone is too small; with the second, 1194 of 1200 adhere
    assert steps_to_99(log, 0) == 200
    # seed 1: single rows read 99 %, but no 1,000 pooled episodes do
    assert steps_to_threshold(log, 1, 1, 0.99) == 100
    assert steps_to_99(log, 1) is None
    assert steps_to_99(log, 1, episodes=500) == 100
    assert steps_to_99(log, 2) is None  # no rows


def test_the_printed_summary_names_both_milestones_and_reads_old_summaries():
    summary = {"final_adherence": [0.995], "steps_to_90": [409600], "steps_to_99": [None],
               "final_episode_length": [45.0], "env_steps_per_seed": 1_000_000,
               "wall_seconds": 60.0, "env_steps_per_second": None}
    text = format_summary(summary)
    assert "90% adherence at 409,600 steps" in text
    assert "99% (1,000 episodes pooled) not reached" in text and "at not reached" not in text
    del summary["steps_to_99"]  # a run written before the field existed
    assert "99% (1,000 episodes pooled) not reached" in format_summary(summary)


def test_the_summary_says_that_steps_were_rounded_down_to_whole_updates():
    from normrl.train.config import TrainConfig, with_preset

    config = with_preset(TrainConfig(total_steps=100_000))
    done = config.num_updates * config.batch_size
    summary = {"final_adherence": [0.5], "steps_to_90": [None], "steps_to_99": [None],
               "final_episode_length": [45.0], "env_steps_per_seed": done,
               "wall_seconds": 6.0, "env_steps_per_second": None, "config": config.to_json()}
    first = format_summary(summary).splitlines()[0]
    assert f"{done:,} env steps each (--steps 100,000 rounded down to whole updates of " \
        f"{config.batch_size:,})" in first and done == 98_304
    tiny = with_preset(TrainConfig(total_steps=1000))  # less than one update: one update
    summary.update(config=tiny.to_json(), env_steps_per_seed=tiny.batch_size)
    assert "(--steps 1,000 rounded up to whole updates of 8,192)" in format_summary(summary)
    exact = with_preset(TrainConfig(total_steps=done))
    summary.update(config=exact.to_json(), env_steps_per_seed=done)
    assert "rounded" not in format_summary(summary)


def train_help(capsys) -> str:
    import pytest

    from normrl.cli import build_parser

    with pytest.raises(SystemExit):
        build_parser().parse_args(["train", "--help"])
    return " ".join(capsys.readouterr().out.split())  # argparse wraps lines anywhere


def test_train_help_shows_the_default_presets_values_and_every_file_written(capsys):
    from normrl.train.config import PRESETS, TrainConfig, _show

    text = train_help(capsys)
    chosen = TrainConfig.preset
    assert chosen == "fast"
    options = text[text.index("options:"):]
    for name, value in PRESETS[chosen].items():
        after_flag = options[options.index(f" --{name.replace('_', '-')}"):]
        shown = after_flag[after_flag.index("(default: ") + len("(default: "):]
        assert shown.startswith(f"{_show(value)};") or shown.startswith(f"{_show(value)})"), \
            (name, shown[:40])
    assert "(default: 128; --preset paper: 16, none: 16)" in text
    assert "(default: 64 64; --preset paper: 256 256 256" in text
    for written in ("config.json", "metrics.csv", "summary.json", "checkpoint.npz",
                    "curve.png", "episode.gif"):
        assert written in text
    assert "rounded down to whole updates" in text


def test_the_preset_table_lists_the_fast_presets_reset_ratio(root):
    from normrl.train.config import PRESETS

    table = [line for line in (root / "docs" / "training.md").read_text().splitlines()
             if line.startswith("|") and "--reset-ratio" in line]
    assert len(table) == 1
    assert f"({PRESETS['fast']['reset_ratio']})" in table[0]
