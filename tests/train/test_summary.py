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
    assert "90% adherence at 409,600" in text and "99% (1,000 episodes pooled) at not reached" \
        in text
    del summary["steps_to_99"]  # a run written before the field existed
    assert "99% (1,000 episodes pooled) at not reached" in format_summary(summary)
