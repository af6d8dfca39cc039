"""PPO-Lagrangian's pieces: the multiplier's projected ascent, the penalised advantage, the
cost weights of a total or per-norm limit, and the cost critic's GAE."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest

from normrl.errors import NormrlError
from normrl.train import lagrangian
from normrl.train.config import TrainConfig


def test_the_multiplier_rises_above_the_limit_falls_below_and_stays_non_negative():
    lam = jnp.asarray([0.5, 0.5])
    limits = jnp.asarray([1.0, 1.0])
    up = lagrangian.update_multiplier(lam, jnp.asarray([3.0, 0.0]), limits, 0.1, jnp.float32(4))
    np.testing.assert_allclose(up, [0.7, 0.4])
    down = lagrangian.update_multiplier(jnp.asarray([0.05, 0.0]), jnp.zeros(2), limits, 0.1,
                                        jnp.float32(4))
    np.testing.assert_array_equal(down, [0.0, 0.0])
    same = lagrangian.update_multiplier(lam, jnp.asarray([9.0, 9.0]), limits, 0.1,
                                        jnp.float32(0))
    np.testing.assert_array_equal(same, lam)  # no episode ended: no estimate, no change


def test_the_penalised_advantage():
    adv = jnp.asarray([1.0, 2.0])
    cost_adv = jnp.asarray([[1.0, 0.0], [0.0, 2.0]])
    np.testing.assert_array_equal(lagrangian.penalised_advantage(adv, cost_adv, jnp.zeros(2)),
                                  adv)
    out = lagrangian.penalised_advantage(adv, cost_adv, jnp.asarray([1.0, 3.0]))
    np.testing.assert_allclose(out, [(1 - 1) / 5, (2 - 6) / 5])


def test_cost_weights_total_or_per_norm():
    w, d = lagrangian.cost_weights((2.0,), 3)
    np.testing.assert_array_equal(w, np.ones((1, 3)))
    w, d = lagrangian.cost_weights((0.0, 1.0, 0.5), 3)
    np.testing.assert_array_equal(w, np.eye(3))
    np.testing.assert_array_equal(d, [0.0, 1.0, 0.5])
    with pytest.raises(NormrlError, match="gives 2 numbers and the institution has 3 norms"):
        lagrangian.cost_weights((1.0, 1.0), 3)


@pytest.mark.parametrize("limit", [-1.0, float("nan"), float("inf")])
def test_a_bad_cost_limit_is_refused(limit):
    with pytest.raises(NormrlError, match="--cost-limit takes finite numbers ≥ 0"):
        TrainConfig(cost_limit=(limit,)).validate()


def test_cost_gae_is_the_discounted_cost_to_go_with_a_zero_critic():
    costs = jnp.zeros((4, 1, 2)).at[2, 0, 0].set(1.0).at[0, 0, 1].set(1.0)
    done = jnp.zeros((4, 1), bool)
    adv, target = lagrangian.cost_gae(costs, jnp.zeros((4, 1, 2)), done, jnp.zeros((1, 2)),
                                      0.5, 1.0)
    np.testing.assert_allclose(target[:, 0, 0], [0.25, 0.5, 1.0, 0.0])
    np.testing.assert_allclose(target[:, 0, 1], [1.0, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(adv, target)


@pytest.mark.parametrize("argv,message", [
    (["--cost-limit", "-1"], "--cost-limit takes finite numbers ≥ 0 (violations per episode), "
                             "got -1.0"),
    (["--cost-limit", "inf"], "--cost-limit takes finite numbers ≥ 0"),
    (["--lagrangian-lr", "0"], "--lagrangian-lr must be a finite number > 0"),
    (["--shield", "--recurrent", "8"], "--shield and --cost-limit train a feed-forward policy"),
])
def test_normrl_train_refuses_bad_constraint_flags_in_one_line(capsys, tmp_path, argv, message):
    from normrl.cli import main

    assert main(["train", *argv, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and not any(tmp_path.iterdir())


def test_a_cost_limit_that_is_not_a_number_is_refused_by_the_parser(capsys, tmp_path):
    from normrl.cli import main

    with pytest.raises(SystemExit) as exit_info:
        main(["train", "--cost-limit", "abc", "--out", str(tmp_path)])
    assert exit_info.value.code == 2
    assert "argument --cost-limit: invalid float value: 'abc'" in capsys.readouterr().err


def test_the_multi_agent_trainer_refuses_the_cost_limit():
    from normrl.train.ippo import IPPO

    with pytest.raises(NormrlError, match="--cost-limit is for single-agent training"):
        IPPO(TrainConfig(cost_limit=(0.1,)), env=None, env_params=None)  # before the env is read
