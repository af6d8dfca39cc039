"""The functional norm wrapper around a plain JAX environment (gymnax's 5-tuple protocol)."""

from __future__ import annotations

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import normrl
from normrl.functional import NormEnv
from normrl.functional.base import sample_grounding, split_part
from normrl.grounding import Grounding
from normrl.monitor import Monitor
from tests.corridor import (DOMAIN, GROUNDING, INSTITUTION, LEFT, LENGTH, PAY, RIGHT, TAKE,
                            Corridor, Params, dict_labels, labels)

KEY = jax.random.key(0)
ADHERENT = [LEFT] * LENGTH + [TAKE] + [RIGHT] * LENGTH + [PAY]
SWAPPED = GROUNDING.replace(arts={"Goods": "till", "PayPlace": "shelf"})


def wrapped(**kw) -> NormEnv:
    return normrl.wrap(Corridor(), INSTITUTION, DOMAIN, GROUNDING, labeling=labels, **kw)


def run(env, params, actions, key=KEY):
    _, state = env.reset(key, params)
    out = []
    for a in actions:
        step = env.step(key, state, jnp.int32(a), params)
        state = step[1]
        out.append(step)
    return out


def test_an_adherent_episode_ends_with_the_adherence_reward():
    env = wrapped()
    steps = run(env, env.make_params(), ADHERENT)
    *_, (_, state, reward, terminated, truncated, info) = steps
    assert bool(terminated) and not bool(truncated) and bool(info["adheres"])
    assert np.asarray(info["ns"]).tolist() == [1, 1, 1] and int(info["cost"]) == 0
    assert float(reward) == pytest.approx(1.0 - 1e-4)
    assert not any(bool(s[3]) for s in steps[:-1])
    assert int(state.x) == LENGTH - 1 and int(state.inner.x) == LENGTH - 1  # reads through


def test_norm_states_equal_the_monitor_on_the_labelled_frames():
    env = wrapped()
    params = env.make_params()
    actions = [PAY, TAKE, RIGHT, RIGHT, PAY, LEFT, TAKE, RIGHT, PAY]
    _, state = env.reset(KEY, params)
    frames, ns = [], []
    for a in actions:
        obs, nxt, *_, info = env.step(KEY, state, jnp.int32(a), params)
        frames.append(labels(state.inner, jnp.int32(a), nxt.inner, {}))
        ns.append(np.asarray(info["ns"]))
        state = nxt
    stacked = {c: jnp.stack([f[c] for f in frames]) for c in frames[0]}
    expected, _ = Monitor(INSTITUTION).run(GROUNDING.masks(INSTITUTION, DOMAIN), stacked)
    np.testing.assert_array_equal(np.stack(ns), np.asarray(expected))
    assert 2 in np.stack(ns)  # the pay before the take is a violation


def test_a_plain_mapping_frame_gives_the_same_episode():
    typed, plain = wrapped(), normrl.wrap(Corridor(), INSTITUTION, DOMAIN, GROUNDING,
                                          labeling=dict_labels)
    a, b = (run(e, e.make_params(), ADHERENT) for e in (typed, plain))
    for x, y in zip(a, b):
        chex.assert_trees_all_equal(x[2:], y[2:])


def test_setting_from_files_and_observe_norms(tmp_path):
    env = wrapped(observe_norms=True)
    obs, _ = env.reset(KEY, env.make_params())
    assert obs.shape == (Corridor.observation_size + 3 * 3,) == (env.observation_size,)
    np.testing.assert_array_equal(np.asarray(obs[-9:]), np.tile([1, 0, 0], 3))
    path = tmp_path / "grounding.yaml"
    path.write_text("grounding:\n  roles: {Buyer: [walker]}\n  acts: {GetGoods: [take], "
                    "Pay: [pay]}\n  arts: {Goods: [shelf], PayPlace: [till]}\n")
    from_file = normrl.wrap(Corridor(), INSTITUTION, DOMAIN, str(path), labeling=labels)
    assert from_file.grounding == GROUNDING


def test_jit_and_vmap_over_keys_states_and_params_without_recompiling():
    env = wrapped()
    fixed = [env.make_params(g) for g in (GROUNDING, SWAPPED)]
    weighted = [env.make_params([GROUNDING, SWAPPED], weights=w) for w in ((1, 1), (1, 3))]

    def episode(keys, params):
        _, state = jax.vmap(env.reset, (0, None))(keys, params)

        def body(state, action):
            out = jax.vmap(env.step, (0, 0, None, None))(keys, state, action, params)
            return out[1], out[5]["ns"]

        return jax.lax.scan(body, state, jnp.asarray(ADHERENT))[1]

    one = jax.jit(chex.assert_max_traces(episode, n=1))
    two = jax.jit(chex.assert_max_traces(lambda k, p: episode(k, p), n=1))
    chex.clear_trace_counter()
    keys = jax.random.split(KEY, 16)
    good, swapped = (np.asarray(one(keys, p)) for p in fixed)
    assert (good[-1] == 1).all() and not (swapped[-1] == 1).all()
    for p in weighted:
        two(keys, p)
    # params batched too: one grounding per environment
    batched = jax.tree.map(lambda a, b: jnp.stack([a, b]), *fixed)
    ns = jax.jit(jax.vmap(episode, (None, 0)))(keys, batched)
    np.testing.assert_array_equal(np.asarray(ns[0]), good)
    np.testing.assert_array_equal(np.asarray(ns[1]), swapped)


def test_weights_draw_groundings_per_episode():
    env = wrapped()
    params = env.make_params([GROUNDING, SWAPPED], weights=(1, 3))
    _, states = jax.jit(jax.vmap(env.reset, (0, None)))(jax.random.split(KEY, 400), params)
    swapped = np.asarray(states.masks.target[:, 0, 1]).mean()  # Goods -> till
    assert 0.65 < swapped < 0.85


@pytest.mark.parametrize("impl", ["threefry2x32", "rbg"])
@pytest.mark.parametrize("partitionable", [True, False])
def test_split_part_is_the_split_key(impl, partitionable):
    key = jax.random.key(7, impl=impl)
    with jax.threefry_partitionable(partitionable):
        for num in (2, 3):
            split = jax.random.key_data(jax.random.split(key, num))
            for index in range(num):
                np.testing.assert_array_equal(
                    jax.random.key_data(split_part(key, index, num)), split[index])


def test_the_reset_reads_the_two_keys_of_a_split():
    """The grounding draw and the inner reset read split(key)'s keys: the random stream of
    every wrapped world."""
    env = wrapped()
    params = env.make_params([GROUNDING, SWAPPED], weights=(1, 1))
    keys = jax.random.split(KEY, 64)
    _, states = jax.vmap(env.reset, (0, None))(keys, params)
    halves = jax.vmap(jax.random.split)(keys)
    inner = jax.vmap(lambda k: Corridor().reset(k, params.inner)[1])(halves[:, 1])
    drawn = jax.vmap(lambda k: sample_grounding(k, params.groundings,
                                                params.grounding_logits))(halves[:, 0])
    np.testing.assert_array_equal(np.asarray(states.inner.x), np.asarray(inner.x))
    np.testing.assert_array_equal(np.asarray(states.masks.target), np.asarray(drawn.target))
    assert 0 < np.asarray(drawn.target[:, 0, 1]).mean() < 1  # both groundings were drawn


def test_autoreset_and_batched_step():
    env = wrapped()
    params = env.make_params(inner=Params(jnp.int32(3)))
    _, state = env.reset(KEY, params)
    for t in range(3):
        obs, state, _, terminated, truncated, info = env.jit_step(KEY, state, jnp.int32(LEFT),
                                                                  params)
    assert bool(terminated) and not bool(truncated)  # gymnax's done (its time limit) ends it
    _, state = env.reset(KEY, params)
    for t in range(3):
        obs, state, *_, info = env.step_autoreset(KEY, state, jnp.int32(LEFT), params)
    assert int(state.t) == 0 and "final_obs" in info
    _, states = env.jit_batch_reset(jax.random.split(KEY, 8), params)
    for t in range(3):
        obs, states, reward, terminated, truncated, info = env.jit_batch_step(
            KEY, states, jnp.full(8, LEFT), params)
    assert np.asarray(terminated).all() and (np.asarray(states.t) == 0).all()
    assert obs.shape == (8, env.observation_size) and info["ns"].shape == (8, 3)


def test_a_six_tuple_step_and_the_gymnax_step():
    class Split(Corridor):
        def step(self, key, state, action, params):
            obs, state, reward, done, info = super().step(key, state, action, params)
            return obs, state, reward + 0.5, jnp.bool_(False), done, info

    env = normrl.wrap(Split(), INSTITUTION, DOMAIN, GROUNDING, labeling=labels)
    params = env.make_params(inner=Params(jnp.int32(2)))
    _, state = env.reset(KEY, params)
    obs, state, reward, terminated, truncated, _ = env.step(KEY, state, jnp.int32(LEFT), params)
    assert float(reward) == pytest.approx(0.5 - 1e-4)
    *_, done, info = env.gymnax_step(KEY, state, jnp.int32(LEFT), params)
    assert bool(done) and set(info) >= {"ns", "cost", "adheres", "final"}


# -- bad input -------------------------------------------------------------------------------

def test_a_labeling_with_python_control_flow_is_named():
    def branchy(state, action, next_state, info):
        if action == TAKE:  # Python control flow on a traced value
            return labels(state, action, next_state, info)
        return {}

    with pytest.raises(normrl.functional.LabelingError, match="labeling function .*branchy is not "
                                                             "traceable"):
        normrl.wrap(Corridor(), INSTITUTION, DOMAIN, GROUNDING, labeling=branchy)


@pytest.mark.parametrize("out,match", [
    ({"active": jnp.zeros((1, 3), bool)}, r"class 'active' has shape \(1, 3\); the domain "
                                          r"'corridor' expects \(1, 4\)"),
    ({"holds": jnp.zeros((1, 2), bool)}, "unknown class 'holds'"),
    ([1, 2], "returned list"),
])
def test_a_wrong_frame_fails_at_wrap_time_naming_function_class_and_shape(out, match):
    def wrong(state, action, next_state, info):
        return out

    with pytest.raises(normrl.functional.LabelingError, match=f"wrong.*{match}"):
        normrl.wrap(Corridor(), INSTITUTION, DOMAIN, GROUNDING, labeling=wrong)


def test_an_unknown_name_in_the_typed_frame():
    from tests.corridor import SPEC

    with pytest.raises(normrl.functional.LabelingError, match="unknown behavior 'paid'.*pay"):
        SPEC.empty().set("active", "walker", "paid")
    with pytest.raises(normrl.functional.LabelingError, match="unknown class 'hold'.*has"):
        SPEC.frame(hold={("walker", "shelf"): True})


def test_an_environment_off_the_protocol_is_named():
    class NoReset:
        def step(self, key, state, action, params):
            return ()

    class ThreeArgs(Corridor):
        def step(self, key, state, action):
            return ()

    class FourTuple(Corridor):
        def step(self, key, state, action, params):
            return super().step(key, state, action, params)[:4]

    for env, match in ((NoReset(), "NoReset has no reset"),
                       (ThreeArgs(), r"ThreeArgs.step takes 3 arguments \(key, state, action\)"),
                       (FourTuple(), "FourTuple.step returned a 4-tuple")):
        with pytest.raises(normrl.functional.ProtocolError, match=match):
            normrl.wrap(env, INSTITUTION, DOMAIN, GROUNDING, labeling=labels)


def test_an_inadmissible_grounding_is_refused_at_wrap_time():
    bad = Grounding.from_dict({"roles": {"Buyer": ["walker"]}, "acts": {"GetGoods": ["take"],
                               "Pay": ["pay"]}, "arts": {"Goods": ["shelf"], "PayPlace": ["door"]}})
    with pytest.raises(normrl.GroundingError, match="door"):
        normrl.wrap(Corridor(), INSTITUTION, DOMAIN, bad, labeling=labels)


def test_a_gymnax_style_optional_params_argument_is_accepted():
    class OptionalParams(Corridor):
        def step(self, key, state, action, params=None):
            return super().step(key, state, action, params)

    env = normrl.wrap(OptionalParams(), INSTITUTION, DOMAIN, GROUNDING, labeling=labels)
    assert env.num_actions == 4
