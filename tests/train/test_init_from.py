"""Fine-tuning from a checkpoint (``--init-from``, Experiment 3 B2): the run starts from the
source's policy, a mismatched layout is refused, and ``normrl evaluate`` prints what it
evaluated. (That a fine-tuned run starts above one from scratch is tested on the README's
trained policy, in tests/test_readme.py.)"""

from __future__ import annotations

import jax
import numpy as np
import pytest

from normrl.train import ppo
from normrl.train.config import TrainConfig, with_preset
from normrl.train.evaluate import load_policy
from normrl.train.networks import actor_critic
from normrl.train.run import make_env, run_training

TINY = dict(env="Store3-v0", view="abstract", reward="restart_after_violation", seeds=2,
            num_envs=8, num_steps=8, minibatch_size=64, hidden=(8,), total_steps=2 * 64,
            log_every=1, max_steps=30)


def tiny(out, **changes) -> TrainConfig:
    given = {**TINY, **changes}
    return with_preset(TrainConfig(out=str(out), **given), set(given)).validate()


@pytest.fixture(scope="module")
def source(tmp_path_factory):
    out = tmp_path_factory.mktemp("source")
    run_training(tiny(out), progress=False)
    return out / "checkpoint.npz"


def first_runners(monkeypatch):
    """The runners each run's first chunk of updates starts from."""
    real, seen = ppo.train_chunk_vmapped, []

    def recording(trainer, runners, updates, mesh=None):
        seen.append(jax.device_get(runners))
        return real(trainer, runners, updates, mesh)

    monkeypatch.setattr(ppo, "train_chunk_vmapped", recording)
    return seen


def test_fine_tuning_starts_from_the_source_policy(source, tmp_path, monkeypatch):
    env, env_params = make_env(tiny(tmp_path))
    obs = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(jax.random.key(7), 32),
                                                 env_params)[0]
    seen = first_runners(monkeypatch)
    run_training(tiny(tmp_path / "fine", init_from=str(source)), progress=False)
    run_training(tiny(tmp_path / "scratch"), progress=False)
    fine, scratch = seen[0].params, seen[len(seen) // 2].params
    for trial in range(TINY["seeds"]):
        expected, _ = actor_critic(load_policy(source, trial)[0], obs)
        started, _ = actor_critic(jax.tree.map(lambda x, t=trial: x[t], fine), obs)
        np.testing.assert_array_equal(np.asarray(started), np.asarray(expected))
        from_scratch, _ = actor_critic(jax.tree.map(lambda x, t=trial: x[t], scratch), obs)
        assert not np.allclose(np.asarray(from_scratch), np.asarray(expected))


def test_fine_tuning_refuses_another_layout(source, tmp_path, capsys):
    """``normrl train --init-from`` a store abstract-view policy into the standard view."""
    from normrl.cli import EXIT_BAD_INPUT, main

    out = tmp_path / "cli"
    argv = ["train", "--view", "standard", "--init-from", str(source), "--out", str(out),
            "--steps", "64", "--num-envs", "8", "--num-steps", "8", "--minibatch-size", "64",
            "--hidden", "8", "--no-progress"]
    assert main(argv) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(source) in err[0]
    assert "observations of size" in err[0] and "Only an abstract-view policy transfers" in err[0]
    assert not (out / "metrics.csv").exists() and not (out / "checkpoint.npz").exists()


def test_evaluate_names_the_goods_it_used_and_says_when_none_adheres(source, capsys):
    from normrl.cli import main

    assert main(["evaluate", str(source), "--episodes", "4", "--plan", "4"]) == 0
    header, adherence = capsys.readouterr().out.splitlines()[:2]
    assert "Goods battery" in header and header.startswith("Store3-v0 (abstract view")
    assert main(["evaluate", str(source), "--goods", "drill", "--episodes", "4",
                 "--plan", "4"]) == 0
    printed = capsys.readouterr().out
    assert "Goods drill" in printed.splitlines()[0]
    # two updates of 8 x 8 steps and a 30-step limit: this policy buys nothing yet
    assert "adherence rate        0.000" in printed
    assert "length / optimum      no adherent episode" in printed


def test_evaluate_through_the_shield_commits_no_violation_the_policy_alone_does(source, capsys):
    import json

    from normrl.cli import main
    from normrl.experiments.evaluation import evaluate_trials

    argv = ["evaluate", str(source), "--episodes", "64", "--plan", "0", "--stochastic", "--json"]
    rates = {}
    for flag in ("--no-shield", "--shield"):
        assert main([*argv, flag]) == 0
        result = json.loads(capsys.readouterr().out)
        assert result["shield"] == (flag == "--shield")
        rates[flag] = result["norm_violation_rate"]
    assert sum(rates["--no-shield"]) > 0  # this barely trained policy violates on its own ...
    assert rates["--shield"] == [0.0] * 3  # ... and never through the shield
    shielded = evaluate_trials(source, episodes=16, plan=0, shield=True)  # every trial at once
    assert len(shielded.trials) == 2
    assert all(rate == 0.0 for t in shielded.trials for rate in t.norm_violation_rate)


def test_a_fine_tuned_run_evaluates_as_its_source_before_it_learns(source, tmp_path):
    """``--init-from`` into the factory yard with a zero learning rate: the fine-tuned
    checkpoint's evaluation (every trial, sampled actions) equals the source's zero-shot one
    in the yard, episode keys and all. Whatever fine-tuning changes after this, it starts
    from the source's policy, grounding and evaluation."""
    from normrl.experiments.evaluation import evaluate_trials

    yard = dict(env="FactoryYard-v0", institution="store-basic")
    run_training(tiny(tmp_path / "b2", **yard, lr=0.0, init_from=str(source)), progress=False)
    fine = evaluate_trials(tmp_path / "b2" / "checkpoint.npz", episodes=16, plan=0)
    zero_shot = evaluate_trials(source, episodes=16, plan=0, **yard)
    assert (fine.env, fine.goods) == (zero_shot.env, zero_shot.goods) == ("FactoryYard-v0", [])
    assert fine.trials == zero_shot.trials


def test_fine_tuning_improves_a_weak_source_in_a_toy_world(tmp_path):
    """The corridor of the tests (a module:factory): a source trained 2 updates (adherent in
    a few of its episodes), fine-tuned 60 more with ``--init-from``, adheres in most."""
    from normrl.experiments.evaluation import evaluate_trials

    corridor = dict(env="tests.corridor:make_corridor", reward="stop_after_violation",
                    max_steps=20, num_envs=16, num_steps=16, minibatch_size=128, hidden=(16,),
                    lr=3e-3, anneal_lr=False, seeds=2)
    run_training(tiny(tmp_path / "weak", **corridor, total_steps=2 * 256), progress=False)
    weak = tmp_path / "weak" / "checkpoint.npz"
    run_training(tiny(tmp_path / "tuned", **corridor, total_steps=60 * 256,
                      log_every=10, init_from=str(weak)), progress=False)
    before = evaluate_trials(weak, episodes=64, plan=0)
    after = evaluate_trials(tmp_path / "tuned" / "checkpoint.npz", episodes=64, plan=0)
    for was, now in zip(before.trials, after.trials):
        assert now.adherence_rate > was.adherence_rate + 0.5, (before, after)


def test_fine_tuning_refuses_the_other_observation_frame(source, tmp_path):
    from normrl.errors import NormrlError

    # the same observation size, so the layout check alone would let it through
    with pytest.raises(NormrlError, match="other observation frame.*--egocentric"):
        run_training(tiny(tmp_path / "ego", init_from=str(source), egocentric=True),
                     progress=False)
