"""A grounding is data: a batch of environments with different groundings gives the
states each gives alone, and a new grounding does not recompile."""

from __future__ import annotations

from pathlib import Path

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from normrl import load_setting
from normrl.monitor import Monitor

ROOT = Path(__file__).resolve().parents[2]
FILES = ("institutions/store.yaml", "institutions/store-3.domain.yaml",
         "institutions/store-3.grounding.yaml")


@pytest.fixture(scope="module")
def setting(root):
    return load_setting(*(root / f for f in FILES))


def _groundings(setting):
    base = setting.grounding
    return [base, base.replace(arts={"Goods": "drill"}), base.replace(arts={"Goods": ["ax", "drill"]}),
            base.replace(arts={"PayPlace": "door", "ExitPlace": "register"})]


def _random_frames(domain, steps, batch, seed):
    rng = np.random.default_rng(seed)
    shapes = {cls: domain.shape(cls) for cls in ("active", "used", "at")}
    return {cls: rng.random((batch, steps, *shape)) < 0.12 for cls, shape in shapes.items()}


def test_batch_of_groundings_equals_each_alone(setting):
    monitor = Monitor(setting.institution)
    masks = [g.masks(setting.institution, setting.domain) for g in _groundings(setting)]
    batch = len(masks)
    frames = _random_frames(setting.domain, 60, batch, seed=3)
    stacked_masks = jax.tree.map(lambda *m: jnp.stack(m), *masks)

    def run_one(m, f):
        def body(state, frame):
            state, ns, final = monitor.step(state, frame)
            return state, ns
        return jax.lax.scan(body, monitor.init(m), f)[1]

    batched = np.asarray(jax.jit(jax.vmap(run_one))(stacked_masks, frames))
    for i, m in enumerate(masks):
        alone, _ = monitor.run(m, {cls: v[i] for cls, v in frames.items()})
        np.testing.assert_array_equal(batched[i], np.asarray(alone))
    # the groundings really differ in outcome, so the comparison is not vacuous
    assert len({batched[i].tobytes() for i in range(batch)}) > 1


def test_new_grounding_does_not_recompile(setting):
    monitor = Monitor(setting.institution)

    @jax.jit
    @chex.assert_max_traces(n=1)
    def run(masks, frames):
        def body(state, frame):
            state, ns, _ = monitor.step(state, frame)
            return state, ns
        return jax.lax.scan(body, monitor.init(masks), frames)[1]

    frames = _example_frames(setting)
    outputs = [np.asarray(run(g.masks(setting.institution, setting.domain), frames))
               for g in _groundings(setting)]
    assert len({o.tobytes() for o in outputs}) > 1


def _example_frames(setting):
    from normrl.semantics.timeline import read_trajectory

    timeline = read_trajectory(ROOT / "examples/store-robby.jsonl", setting.domain)
    return {cls: values[timeline.frame_ids()] for cls, values in timeline.table.items()}


def test_run_shares_compiled_code_across_groundings(setting):
    monitor = Monitor(setting.institution)
    frames = {cls: v[0] for cls, v in _random_frames(setting.domain, 30, 1, seed=7).items()}
    groundings = _groundings(setting)
    monitor.run(groundings[0].masks(setting.institution, setting.domain), frames)
    before = monitor_cache_size()
    for g in groundings[1:]:
        monitor.run(g.masks(setting.institution, setting.domain), frames)
    assert monitor_cache_size() == before


def monitor_cache_size() -> int:
    from normrl import monitor as monitor_module

    return monitor_module._jax_runners()[0]._cache_size()


def test_jax_verify_compiles_once_per_length_bucket(setting):
    """Trajectories of different lengths and distinct frames in one power-of-two bucket share
    one compilation."""
    from normrl import monitor as monitor_module
    from normrl.semantics.timeline import Timeline

    monitor = Monitor(setting.institution)
    frames = [{cls: v[0, 0] for cls, v in _random_frames(setting.domain, 1, 1, seed=s).items()}
              for s in range(12)]
    runner = monitor_module._jax_runners()[1]
    lengths = (5, 17, 40, 64)
    # lengths and numbers of distinct frames both vary within their buckets
    timelines = [Timeline.from_frames(setting.domain, [frames[t % (3 + i)] for t in range(n)])
                 for i, n in enumerate(lengths)]
    monitor.run_indexed(setting.masks, timelines[0].table, timelines[0].frame_ids())
    before = runner._cache_size()
    for timeline in timelines[1:]:
        ns, _ = monitor.run_indexed(setting.masks, timeline.table, timeline.frame_ids())
        assert ns.shape[0] == timeline.steps
    assert runner._cache_size() == before
