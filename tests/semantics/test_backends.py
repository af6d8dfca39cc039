"""The NumPy and the JAX backend give identical ns, final and rewards: random institutions
over every registered qualifier (the docs' neverAt included), random groundings, 1-3 agents,
random trajectories, every reward family; and NumPy's batched step (the vector wrappers')
equals JAX's vmapped one."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from normrl.rewards import FAMILIES, RewardParams, norm_reward, reward_init
from normrl.semantics.automaton import stack_trees
from normrl.monitor import Monitor, MonitorState
from normrl.semantics.qualifiers import registered_qualifiers
from normrl.semantics.xp import numpy_namespace
from normrl.testing import random_case

SETTINGS = dict(deadline=None, max_examples=60,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                       HealthCheck.large_base_example])
CLASSES = ("active", "used", "at")


class Draw:
    def __init__(self, data):
        self.data = data

    def integer(self, low: int, high: int) -> int:
        return self.data.draw(st.integers(low, high))


def _numpy_run(monitor, masks, frames, params):
    xp = numpy_namespace()
    norm_agents = monitor.norm_agents(masks)
    role_agents = np.asarray(masks.role).any(axis=0)
    state = monitor.init(masks)
    carry, rows = reward_init(state.ns, xp), []
    for frame in frames:
        prev = state.ns
        state, ns, final = monitor.step(state, frame)
        carry, reward, done = norm_reward(params, carry, prev, ns, norm_agents, role_agents, xp)
        rows.append((ns, final, reward, done))
    return [np.stack([np.asarray(r[i]) for r in rows]) for i in range(4)]


def _jax_run(monitor, masks, frames, params):
    ns, final = monitor.run(masks, {c: np.stack([f[c] for f in frames]) for c in CLASSES})
    norm_agents = monitor.norm_agents(masks)
    role_agents = jnp.asarray(np.asarray(masks.role).any(axis=0))
    empty = monitor.init(masks).ns

    @jax.jit
    def rewards(ns):
        def body(carry, ns_now):
            reward_carry, prev = carry
            reward_carry, reward, done = norm_reward(params, reward_carry, prev, ns_now,
                                                     norm_agents, role_agents)
            return (reward_carry, ns_now), (reward, done)

        return jax.lax.scan(body, (reward_init(empty), empty), ns)[1]

    reward, done = rewards(ns)
    return [np.asarray(x) for x in (ns, final, reward, done)]


@settings(**SETTINGS)
@given(data=st.data(), agents=st.integers(1, 3), family=st.sampled_from(FAMILIES))
def test_numpy_and_jax_give_identical_states_and_rewards(never_at, data, agents, family):
    case = random_case(Draw(data), list(registered_qualifiers().values()), max_norms=4,
                       max_steps=30, agents=agents)
    masks = case.grounding.masks(case.institution, case.domain)
    n = len(case.institution.norms)
    numpy_monitor = Monitor(case.institution, backend="numpy")
    jax_monitor = Monitor(case.institution, backend="jax")
    on_numpy = _numpy_run(numpy_monitor, masks, case.frames,
                          RewardParams.for_family(family, n, backend="numpy"))
    on_jax = _jax_run(jax_monitor, masks, case.frames, RewardParams.for_family(family, n))
    for name, a, b in zip(("ns", "final", "reward", "done"), on_numpy, on_jax):
        assert a.shape == b.shape and a.dtype == b.dtype, (name, a.dtype, b.dtype)
        assert np.array_equal(a, b), f"{name} differs\n{case.describe()}"


@pytest.mark.parametrize("seed", range(3))
def test_batched_numpy_step_equals_vmapped_jax(never_at, seed):
    from normrl.testing import NumpyChooser

    case = random_case(NumpyChooser(np.random.default_rng(seed)),
                       list(registered_qualifiers().values()), max_norms=4, max_steps=20)
    masks = case.grounding.masks(case.institution, case.domain)
    rng = np.random.default_rng(seed)
    batch, steps = 5, 12
    frames = [[{c: rng.random(case.domain.shape(c)) < 0.3 for c in CLASSES}
               for _ in range(batch)] for _ in range(steps)]
    numpy_monitor = Monitor(case.institution, backend="numpy")
    jax_monitor = Monitor(case.institution, backend="jax")
    single = numpy_monitor.init(masks)
    state = MonitorState(single.triples, stack_trees([single.summaries] * batch),
                         None, None)
    jax_state = jax.vmap(lambda _: jax_monitor.init(masks))(jnp.arange(batch))
    jax_step = jax.jit(jax.vmap(jax_monitor.step))
    for t in range(steps):
        stacked = stack_trees(frames[t])
        state, ns, final = numpy_monitor.step(state, stacked)
        jax_state, jax_ns, jax_final = jax_step(jax_state, stacked)
        assert np.array_equal(ns, np.asarray(jax_ns)), t
        assert np.array_equal(final, np.asarray(jax_final)), t


@pytest.mark.parametrize("seed", range(3))
def test_runs_of_identical_frames_on_numpy_equal_the_jax_scan(never_at, seed):
    """NumPy's run_runs skips the rest of a run once the state stops changing; the JAX scan
    steps every step of it (padded to a bucket)."""
    from normrl.semantics.timeline import Timeline
    from normrl.testing import NumpyChooser

    case = random_case(NumpyChooser(np.random.default_rng(seed)),
                       list(registered_qualifiers().values()), max_norms=4, max_steps=10)
    rng = np.random.default_rng(seed)
    frames = [f for f in case.frames for _ in range(int(rng.integers(1, 40)))]
    timeline = Timeline.from_frames(case.domain, frames)
    masks = case.grounding.masks(case.institution, case.domain)
    ns, final = Monitor(case.institution, backend="numpy").run_runs(
        masks, timeline.table, timeline.run_frame, timeline.run_length)
    jax_ns, jax_final = Monitor(case.institution).run_indexed(masks, timeline.table,
                                                              timeline.frame_ids())
    assert ns.shape == (len(frames), len(case.institution.norms))
    assert np.array_equal(ns, np.asarray(jax_ns)) and np.array_equal(final, np.asarray(jax_final))
