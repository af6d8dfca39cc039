"""The experiment table is well-formed: names, dependencies, layouts, the summary table."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from normrl.errors import NormrlError
from normrl.experiments.cli import add_reproduce_parser, budget_from_args
from normrl.experiments.runner import QUICK, Budget
from normrl.experiments.table import (BY_NAME, EXPERIMENTS, FINE_TUNE_STEPS, HELD_OUT_ITEMS,
                                      PAPER_STEPS, SEEN_ITEMS, SETTINGS, STORE_ITEMS,
                                      SUMMARY_COLUMNS, SUMMARY_ROWS, Training, ZeroShot,
                                      closure)


def test_names_are_unique_and_sources_come_first():
    names = [s.name for s in SETTINGS]
    assert len(names) == len(set(names))
    for index, setting in enumerate(SETTINGS):
        for source in setting.sources:
            assert isinstance(BY_NAME[source], Training)
            assert names.index(source) < index


def test_experiments_cover_the_paper():
    assert [e.name for e in EXPERIMENTS] == ["exp1", "exp2", "exp3", "exp4", "beyond",
                                             "transfer", "exp4-short", "safe"]
    for experiment in EXPERIMENTS:
        assert all(BY_NAME[n].experiment == experiment.name for n in experiment.settings)
        assert set(experiment.plotted) <= set(experiment.settings)
        assert all(isinstance(BY_NAME[n], Training) for n in experiment.plotted)
    assert {s.name for s in SETTINGS} == {n for e in EXPERIMENTS for n in e.settings}
    exp4 = [BY_NAME[n] for n in EXPERIMENTS[3].settings]
    assert {(s.view, s.reward) for s in exp4} == {
        (v, r) for v in ("standard", "abstract")
        for r in ("stop_after_violation", "restart_after_violation")}
    assert all(s.institution == "store" and s.env == "Store-v0" for s in exp4)


def test_exp3_transfers_the_exp2_abstract_policy():
    assert BY_NAME["exp3-A"].source == "exp2-abstract" and BY_NAME["exp3-A"].goods == ("drill",)
    assert BY_NAME["exp3-B1"].env == "FactoryYard-v0"
    b2, b3 = BY_NAME["exp3-B2"], BY_NAME["exp3-B3"]
    assert b2.init_from == "exp2-abstract" and not b3.init_from
    assert b2.budget(None) == FINE_TUNE_STEPS and b2.budget(50_000) == 50_000
    assert b2.budget(10**7) == FINE_TUNE_STEPS  # --steps caps the fine-tuning, never extends it
    assert b3.budget(None) == PAPER_STEPS and b3.budget(123) == 123


def test_beyond_holds_items_out():
    assert set(SEEN_ITEMS) | set(HELD_OUT_ITEMS) == set(STORE_ITEMS)
    assert not set(SEEN_ITEMS) & set(HELD_OUT_ITEMS)
    assert BY_NAME["beyond-random"].goods == SEEN_ITEMS
    assert BY_NAME["beyond-random-heldout"].goods == HELD_OUT_ITEMS


def test_the_transfer_settings_train_in_stores_only():
    """The zero-shot sources never see the yard; B2 fine-tunes the 3-norm source there."""
    sources = [BY_NAME["transfer-source"], BY_NAME["transfer-source-5"]]
    assert all(s.env.startswith("Store") and s.preset == "fast" for s in sources)
    assert [s.institution for s in sources] == ["store-basic", "store"]
    assert [s.budget(None) for s in sources] == [1_000_000, 2_000_000]
    yard, yard5 = BY_NAME["transfer-yard"], BY_NAME["transfer-yard-5"]
    assert (yard.source, yard.institution) == ("transfer-source", "store-basic")
    assert (yard5.source, yard5.institution) == ("transfer-source-5", "store")
    assert yard.env == yard5.env == "FactoryYard-v0" and not yard.goods  # the yard's grounding
    b2 = BY_NAME["transfer-yard-b2"]
    assert (b2.env, b2.init_from, b2.budget(None)) == ("FactoryYard-v0", "transfer-source",
                                                       FINE_TUNE_STEPS)
    # no absolute heading to carry over; B2 fine-tunes in the frame its source was trained in
    assert all(dict(s.config)["egocentric"] for s in (*sources, b2))
    # the same navigation actions in the stores and the yard, so the action layout carries over
    assert all(dict(s.config)["navigation"] and dict(s.config)["observe_front"]
               for s in (*sources, b2))
    short = BY_NAME["exp4-B-abstract-short"]
    assert (short.env, short.institution, short.view, short.reward) == (
        "Store-v0", "store", "abstract", "restart_after_violation")
    assert short.budget(None) == 2_000_000 and dict(short.config)["hidden"] == (256, 256, 256)
    # the same setting with search actions, on its own budget
    search = BY_NAME["exp4-B-abstract-search"]
    assert dict(search.config) == dict(short.config, search=True)
    assert (search.env, search.institution, search.view, search.reward) == (
        short.env, short.institution, short.view, short.reward)
    assert search.budget(None) == 1_000_000
    assert search.plan_every_episode and not short.plan_every_episode  # its length per trial
    # the paper's settings keep the reproduce's preset and no configuration of their own
    assert all(not s.preset and not s.config for s in SETTINGS
               if isinstance(s, Training)
               and s.experiment not in ("transfer", "exp4-short", "safe"))


def test_a_setting_config_sits_between_its_preset_and_the_budget_overrides(tmp_path):
    from normrl.experiments.runner import Reproduce

    short = BY_NAME["exp4-B-abstract-short"]
    config = Reproduce(tmp_path, Budget(preset="paper")).train_config(short)
    assert (config.preset, config.num_envs, config.hidden, config.step_penalty) == (
        "fast", 64, (256, 256, 256), 2e-3)
    tiny = Reproduce(tmp_path, Budget(overrides=(("hidden", (8,)),))).train_config(short)
    assert tiny.hidden == (8,) and tiny.num_envs == 64


def test_summary_table_names_known_settings():
    for _, cells in SUMMARY_ROWS:
        assert set(cells) <= set(SUMMARY_COLUMNS)
        for _, names in cells.values():
            assert set(names) <= set(BY_NAME)


def test_every_setting_builds_and_transfers_fit_their_source():
    from normrl.envs.registry import make

    def layout(setting, env, institution, goods):
        source = BY_NAME[setting.source] if isinstance(setting, ZeroShot) else setting
        built, _ = make(env, institution=institution, view=source.view, reward=source.reward,
                        goods=list(goods) or None)
        return built.observation_size, built.num_actions

    for setting in SETTINGS:
        here = layout(setting, setting.env, setting.institution, setting.goods)
        for source in setting.sources:
            s = BY_NAME[source]
            assert here == layout(s, s.env, s.institution, s.goods), setting.name


def test_closure_adds_dependencies_in_order():
    assert [s.name for s in closure(["exp3-A"])] == ["exp2-abstract", "exp3-A"]
    assert [s.name for s in closure(["beyond-single-heldout", "exp1"])] == [
        "exp1", "beyond-single", "beyond-single-heldout"]
    assert len(closure(["all"])) == len(SETTINGS)
    with pytest.raises(NormrlError, match="unknown experiment or setting 'exp5'"):
        closure(["exp5"])


def _parse(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    add_reproduce_parser(parser.add_subparsers())
    return parser.parse_args(["reproduce", *argv])


def test_cli_budgets():
    assert _parse().experiments == ["all"]
    assert budget_from_args(_parse("exp1")) == Budget()
    assert budget_from_args(_parse("--quick")) == QUICK
    quick = budget_from_args(_parse("exp2", "exp4", "--quick", "--seeds", "3", "--greedy"))
    assert (quick.seeds, quick.steps, quick.preset, quick.greedy) == (3, QUICK.steps, "fast", True)
    assert budget_from_args(_parse("--preset", "fast", "--steps", "300000")).steps == 300_000
    with pytest.raises(NormrlError, match="--seeds must be at least 1"):
        budget_from_args(_parse("--seeds", "0"))
    with pytest.raises(SystemExit):
        _parse("--preset", "none")


def test_the_reproduce_parser_does_not_import_jax():
    import subprocess
    import sys

    code = ("import sys; import normrl.experiments.cli, normrl.experiments.report; "
            "print('jax' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "False"


def test_the_safe_settings_train_exp4s_store_with_the_fast_preset_for_1m_steps():
    from normrl.experiments.runner import Reproduce
    from normrl.experiments.table import SAFE_SETTINGS

    reproduce = Reproduce(Path("out"), Budget())  # the paper's budget: preset paper, 4M
    configs = {s.name: reproduce.train_config(s) for s in SAFE_SETTINGS}
    for config in configs.values():
        assert (config.env, config.institution, config.view) == ("Store-v0", "store", "abstract")
        assert (config.preset, config.total_steps, config.seeds) == ("fast", 1_000_000, 10)
    assert [(c.reward, c.shield, c.cost_limit) for c in configs.values()] == [
        ("restart_after_violation", False, ()), ("restart_after_violation", True, ()),
        ("adherence", True, ()), ("adherence", True, ()), ("adherence", False, (0.1,))]
    assert configs["safe-baseline"].num_envs == 128  # the fast preset's, nothing set over it
    assert (configs["shield-adherence"].entropy, configs["shield-adherence"].gamma) == (
        0.05, 0.999)
    potential = configs["shield-adherence-potential"]
    assert (potential.entropy, potential.gamma, potential.potential) == (0.02, 0.999, 1.0)
    assert (potential.lr, potential.anneal_entropy, potential.anneal_lr) == (2e-3, True, False)
    assert (potential.num_envs, potential.minibatch_size) == (64, 256)
    assert configs["shield-adherence"].potential == 0.0
    assert all(s.shielded_evaluation for s in SAFE_SETTINGS)
    assert reproduce.train_config(BY_NAME["exp4-B-abstract"]).preset == "paper"


def test_all_includes_exp5(monkeypatch, tmp_path):
    import normrl.experiments.cli
    import normrl.experiments.exp5
    from normrl.experiments.cli import run_reproduce

    calls = []
    monkeypatch.setattr(normrl.experiments.exp5, "run_exp5",
                        lambda out, **kw: calls.append(("market", out)))
    monkeypatch.setattr(normrl.experiments.cli, "reproduce",
                        lambda names, out, budget, progress=None: calls.append(("table", names))
                        or [])
    run_reproduce(_parse("all", "--quick", "--out", str(tmp_path)))
    assert calls == [("market", f"{tmp_path}/exp5"), ("market", f"{tmp_path}/exp5-tuned"),
                     ("table", ["all"])]
