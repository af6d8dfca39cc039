"""Trials split over CPU devices: the count asked of XLA, the split, and a sharded run that
resumes exactly and learns what the one-device run learns."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from normrl.errors import NormrlError
from normrl.train.devices import ENV_VAR, FLAG, devices_for, request_host_devices


def test_the_seeds_are_shared_evenly():
    assert devices_for(10, 2) == 2
    assert devices_for(3, 2) == 1  # 2 + 1 would leave one device idle half the time anyway
    assert devices_for(1, 16) == 1
    assert devices_for(6, 4) == 3
    assert devices_for(8, 4) == 4


def test_nothing_is_asked_once_jax_is_imported_or_the_flag_is_given():
    import jax  # noqa: F401 - the test process has JAX; its devices can no longer change

    environ = {ENV_VAR: "2"}
    assert request_host_devices(environ) is None
    assert "XLA_FLAGS" not in environ


def test_a_bad_device_count_is_one_clear_error():
    with pytest.raises(NormrlError, match=f"{ENV_VAR}='two'"):
        request_host_devices({ENV_VAR: "two"})
    with pytest.raises(NormrlError, match="at least 1"):
        request_host_devices({ENV_VAR: "0"})


def _python(code: str, **env: str) -> str:
    environ = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", ENV_VAR)}
    environ.update(env)
    out = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True,
                         text=True, env=environ, timeout=600, check=False)
    assert out.returncode == 0, out.stderr[-3000:]
    return out.stdout


def test_a_fresh_process_gets_the_devices_it_asks_for():
    code = """
        from normrl.train.devices import request_host_devices
        print(request_host_devices())
        import jax
        print(len(jax.devices("cpu")))
    """
    assert _python(code, **{ENV_VAR: "2"}).split() == ["2", "2"]
    assert _python(code, **{ENV_VAR: "1"}).split() == ["None", "1"]
    given = _python(code, **{ENV_VAR: "2", "XLA_FLAGS": f"{FLAG}=3"}).split()
    assert given == ["None", "3"]  # the user's own flag wins


def test_the_bench_runs_a_trial_per_device():
    code = """
        from normrl.train.devices import request_host_devices
        request_host_devices()
        from normrl.bench.train import _one_trial_per_core, preset_throughput
        run = preset_throughput("fast", chunks=1, updates_per_chunk=1, seeds=2, num_envs=8,
                                num_steps=8, minibatch_size=32, hidden=(8,))
        print(run["devices"], run["timed_env_steps"])
    """
    assert _python(code, **{ENV_VAR: "2"}).split() == ["2", str(2 * 8 * 8)]
    skipped = _python("""
        from normrl.bench.train import _one_trial_per_core
        print(_one_trial_per_core(1, 1, 1)["skipped"])
    """, **{ENV_VAR: "1"})
    assert "1 cpu device" in skipped


SHARDED_RESUME = """
    import dataclasses, json, sys
    from normrl.train.devices import request_host_devices
    request_host_devices()
    import pytest
    from normrl.train import ppo
    from normrl.train.config import TrainConfig, with_preset
    from normrl.train.metrics import read_metrics
    from normrl.train.run import run_training

    def config(name):
        base = TrainConfig(env="Store3-v0", view="abstract", reward="restart_after_violation",
                           total_steps=4 * 16 * 16, seeds=2, log_every=1, checkpoint_every=2,
                           num_envs=16, num_steps=16, minibatch_size=64, hidden=(16,),
                           out=f"{sys.argv[1]}/{name}")
        return with_preset(base, {"env", "view", "reward", "total_steps", "seeds", "out",
                                  "log_every", "checkpoint_every", "num_envs", "num_steps",
                                  "minibatch_size", "hidden"})

    whole = run_training(config("whole"), progress=False).summary
    calls, real_chunk = [0], ppo.train_chunk_vmapped

    def dying_chunk(*args):
        calls[0] += 1
        if calls[0] == 3:
            raise KeyboardInterrupt
        return real_chunk(*args)

    ppo.train_chunk_vmapped = dying_chunk
    try:
        run_training(config("resumed"), progress=False)
    except KeyboardInterrupt:
        pass
    ppo.train_chunk_vmapped = real_chunk
    resumed = run_training(config("resumed"), resume=True, progress=False).summary
    rows = {n: read_metrics(f"{sys.argv[1]}/{n}/metrics.csv") for n in ("whole", "resumed")}
    print(json.dumps({"devices": [whole["devices"], resumed["devices"]], **rows}))
"""


@pytest.mark.slow
def test_a_run_split_over_two_devices_resumes_exactly_and_matches_one_device(tmp_path):
    code = SHARDED_RESUME.replace("sys.argv[1]", repr(str(tmp_path)))
    result = json.loads(_python(code, **{ENV_VAR: "2"}).splitlines()[-1])
    assert result["devices"] == [2, 2]
    skip = {"steps_per_second"}
    for x, y in zip(result["whole"], result["resumed"], strict=True):
        assert {k: v for k, v in x.items() if k not in skip} == \
               {k: v for k, v in y.items() if k not in skip}

    from normrl.train.config import TrainConfig, with_preset
    from normrl.train.run import run_training

    base = TrainConfig(env="Store3-v0", view="abstract", reward="restart_after_violation",
                       total_steps=4 * 16 * 16, seeds=2, log_every=1, checkpoint_every=2,
                       num_envs=16, num_steps=16, minibatch_size=64, hidden=(16,),
                       out=str(tmp_path / "one-device"))
    one = run_training(with_preset(base, {"env", "view", "reward", "total_steps", "seeds",
                                          "out", "log_every", "checkpoint_every", "num_envs",
                                          "num_steps", "minibatch_size", "hidden"}),
                       progress=False)
    assert one.summary["devices"] == 1
    from normrl.train.metrics import read_metrics

    single = read_metrics(tmp_path / "one-device" / "metrics.csv")
    # the first rollout samples from the initial policies with the same keys; float sums in
    # batches of other shapes may differ in the last bits, so compare to a tolerance
    first = [r for r in single if r["update"] == 1]
    sharded_first = [r for r in result["whole"] if r["update"] == 1]
    for key in ("episodes", "episode_return", "adherence_rate"):
        np.testing.assert_allclose([r[key] for r in first], [r[key] for r in sharded_first],
                                   rtol=0.02, atol=1e-3)


@pytest.mark.slow
def test_ippo_splits_its_seeds_too():
    code = """
        from normrl.train.devices import request_host_devices
        request_host_devices()
        import numpy as np
        from normrl.envs.market.make import make_market
        from normrl.train.config import TrainConfig, with_preset
        from normrl.train.ippo import train_seeds
        given = dict(env="Market-v0", institution="market", view="abstract",
                     reward="transitions", num_envs=8, num_steps=8, minibatch_size=64,
                     total_steps=8 * 8 * 2)
        config = with_preset(TrainConfig(**given), set(given)).resolved()
        env, params = make_market(institution="market", items=3, view="abstract",
                                  reward="transitions", max_steps=50)
        runners, metrics = train_seeds(config, env, params, seeds=2, chunks=2)
        print(len(runners.update.sharding.device_set),
              bool(np.isfinite(metrics["episode_return"]).all()))
    """
    assert _python(code, **{ENV_VAR: "2"}).split() == ["2", "True"]


def test_the_monitor_bench_shares_its_environments_over_the_devices():
    code = """
        from normrl.train.devices import request_host_devices
        request_host_devices()
        from normrl.bench.monitor import throughput
        for envs in (4, 3):  # 3 environments do not split over 2 devices: one holds them
            run = throughput(envs=envs, steps=16, repeats=1, log=lambda line: None)
            print(run["host_devices"])
    """
    assert _python(code, **{ENV_VAR: "2"}).split() == ["2", "1"]
