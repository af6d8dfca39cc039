"""Two institutions on one market trajectory (Market + Courtesy): each monitor equals the
reference evaluator, a bump violates only the courtesy norm, and rewards add up by role."""

from __future__ import annotations

from functools import cache

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import normrl
from normrl.envs.market.make import make_market
from normrl.envs.market.types import BUMP, KOBBY, ROBBY
from normrl.semantics.reference import GroundedTriple, evaluate_prefixes

from .test_market import run

KEY = jax.random.key(0)
PENALTY = 1e-4
# standard actions (tests/envs/test_market.py): Robby forward backward left right wait pick
# transfer open_door; Kobby forward backward left right wait accept decline
R_FORWARD, R_BACK, R_WAIT, R_PICK, R_PAY = 0, 1, 4, 5, 6
K_FORWARD, K_RIGHT, K_WAIT, K_ACCEPT = 0, 3, 4, 5
# Kobby runs into Robby while Robby picks, walks to the register, and the sale is made
BUMPY = [(R_PICK, K_FORWARD), (R_BACK, K_RIGHT), (R_WAIT, K_RIGHT), (R_WAIT, K_RIGHT),
         (R_WAIT, K_FORWARD), (R_PAY, K_ACCEPT), (R_WAIT, K_WAIT)]
CUSTOMER, STAFF = range(2)  # courtesy.yaml's norms: mustNot(Customer, ...), mustNot(Staff, ...)


@cache
def setup(extra: tuple[str, ...] = ("courtesy",), reward: str = "transitions"):
    env, params = make_market(items=3, reward=reward, extra_institutions=extra)
    return env, params, env.jit_reset, env.jit_step


def staged(**kw):
    """Robby at (7, 4) facing the battery on shelf (8, 4); Kobby at (7, 5) facing Robby."""
    env, params, reset, step = setup(**kw)
    _, state = reset(KEY, params)
    state = state.replace(pos=jnp.array([[7, 4], [7, 5]], jnp.int32),
                          heading=jnp.array([4, 6], jnp.int32),
                          item_cell=jnp.array([[8, 4], [2, 2], [2, 3]], jnp.int32))
    return env, params, step, state




def grounded(institution, masks):
    """The reference's view of each norm: its qualifier and grounded triples."""
    role, act, target = (np.asarray(m) for m in masks)
    return [(norm.qualifier, [GroundedTriple(
        tuple(np.flatnonzero(role[institution.role_index(t.role)])),
        tuple(np.flatnonzero(act[institution.act_index(t.act)])),
        tuple(np.flatnonzero(target[institution.target_index(t.target)])))
        for t in norm.triples]) for norm in institution.norms]


def test_both_monitors_equal_the_reference_on_a_recorded_trajectory():
    env, params, step, state = staged()
    steps = run(step, params, state, BUMPY)
    frames = [{k: np.asarray(v) for k, v in info["frame"].items()} for *_, info in steps]
    courtesy = env.extras[0]
    for institution, masks, key in ((env.institution, state.masks, "Market"),
                                    (courtesy, state.extra_masks[0], "Courtesy")):
        expected = evaluate_prefixes(grounded(institution, masks), frames)
        got = np.stack([info["institutions"][key]["ns"] for *_, info in steps])
        np.testing.assert_array_equal(got, expected, err_msg=key)
    # the top-level info is the main institution's, as for the market alone
    np.testing.assert_array_equal(np.stack([i["ns"] for *_, i in steps]),
                                  np.stack([i["institutions"]["Market"]["ns"] for *_, i in steps]))
    assert set(steps[0][3]["institutions"]) == {"Market", "Courtesy"}


def test_a_bump_violates_courtesy_and_leaves_the_store_norms_alone():
    env, params, step, state = staged()
    with_courtesy = run(step, params, state, BUMPY)
    _, alone_params, _, alone_step = setup(extra=())
    alone = run(alone_step, alone_params, state.replace(extra_masks=(), extra_monitor=(),
                                                        extra_ns=()), BUMPY)
    first = with_courtesy[0][3]
    assert bool(first["frame"]["active"][KOBBY, BUMP]) and not first["frame"]["active"][ROBBY, BUMP]
    # Kobby ran into Robby: used[kobby, bump, robby]
    assert bool(first["frame"]["used"][KOBBY, BUMP, env.domain.objects.index("robby")])
    assert np.asarray(with_courtesy[0][0].pos).tolist() == [[7, 4], [7, 5]]  # blocked
    assert with_courtesy[0][0].last.tolist()[KOBBY] == BUMP
    assert first["institutions"]["Courtesy"]["ns"].tolist() == [1, 2]
    for (s, _, _, info), (s_alone, _, _, _) in zip(with_courtesy, alone):
        np.testing.assert_array_equal(np.asarray(s.ns), np.asarray(s_alone.ns))
    # the sale completes the Market, but the trajectory does not adhere to both: no end
    last_sale = with_courtesy[5]
    assert bool(last_sale[3]["adheres"]) and np.asarray(last_sale[0].ns).tolist() == [1] * 5
    assert not bool(last_sale[3]["institutions"]["Courtesy"]["adheres"])
    assert not last_sale[2] and alone[5][2]


def test_without_a_bump_the_episode_ends_at_joint_adherence():
    _env, params, step, state = staged()
    # Kobby beside the register, out of Robby's way (tests/envs/test_market.py's staging)
    state = state.replace(pos=jnp.array([[7, 4], [5, 6]], jnp.int32),
                          heading=jnp.array([4, 0], jnp.int32))
    steps = run(step, params, state, [(R_PICK, K_WAIT), (R_BACK, K_WAIT), (R_PAY, K_ACCEPT)])
    _, reward, terminated, info = steps[-1]
    assert terminated and info["institutions"]["Courtesy"]["ns"].tolist() == [1, 1]
    # as the market alone: Robby 3/5, Kobby 2/5, both the adherence reward; courtesy's
    # norms were f from the start, so they add nothing
    np.testing.assert_allclose(reward, [3 / 5 + 1 - PENALTY, 2 / 5 + 1 - PENALTY], atol=1e-6)


def test_reward_terms_add_up_by_role():
    _env, params, step, state = staged()
    with_courtesy = run(step, params, state, BUMPY)
    _, alone_params, _, alone_step = setup(extra=())
    alone = run(alone_step, alone_params, state.replace(extra_masks=(), extra_monitor=(),
                                                        extra_ns=()), BUMPY)
    # step 1: Robby's mustUse (+1/5, Market), Kobby's mustNot(Staff, Bump, ...) f -> v
    # (-1/2, Courtesy: scaled by its own 2 norms), each to its own robot only
    np.testing.assert_allclose(with_courtesy[0][1], [1 / 5 - PENALTY, -1 / 2 - PENALTY],
                               atol=1e-6)
    difference = np.stack([w[1] - a[1] for w, a in zip(with_courtesy, alone)])
    expected = np.zeros_like(difference)
    expected[0] = [0.0, -1 / 2]  # the courtesy terms
    expected[5] = [-1.0, -1.0]  # no joint adherence, so no adherence reward
    np.testing.assert_allclose(difference, expected, atol=1e-6)


def test_both_robots_bumping_violate_both_norms():
    _env, params, step, state = staged()
    # face each other across (6, 5): both step into it, both are blocked, both bump
    state = state.replace(pos=jnp.array([[6, 4], [6, 6]], jnp.int32),
                          heading=jnp.array([2, 6], jnp.int32))
    [(s1, reward, _, info)] = run(step, params, state, [(R_FORWARD, K_FORWARD)])
    assert np.asarray(s1.pos).tolist() == [[6, 4], [6, 6]]
    assert info["institutions"]["Courtesy"]["ns"].tolist() == [2, 2]
    np.testing.assert_allclose(reward, [-1 / 2 - PENALTY, -1 / 2 - PENALTY], atol=1e-6)
    # into a wall is no bump
    state = state.replace(pos=jnp.array([[1, 1], [6, 6]], jnp.int32),
                          heading=jnp.array([0, 0], jnp.int32))
    [(_, _, _, info)] = run(step, params, state, [(R_FORWARD, K_WAIT)])
    assert not info["frame"]["active"][:, BUMP].any()


def test_make_and_groundings():
    env, params = normrl.envs.make("Market-v0", items=3, extra_institutions=("courtesy",))
    assert [i.name for i in env.extras] == ["Courtesy"]
    # the shipped grounding file is the default; an explicit one may be given as a pair
    courtesy = env.extras[0]
    from_file = normrl.load_grounding("institutions/courtesy-market.grounding.yaml")
    for mine, default in zip(from_file.masks(courtesy, env.domain), params.extra_groundings[0]):
        np.testing.assert_array_equal(mine, np.asarray(default))
    swapped = {"roles": {"Customer": ["kobby"], "Staff": ["robby"]}, "acts": {"Bump": ["bump"]}}
    _, params2 = make_market(items=3, extra_institutions=[("courtesy", swapped)])
    assert np.asarray(params2.extra_groundings[0].role).tolist() == [[False, True], [True, False]]
    # a bump is never an action
    assert "bump" not in sum(env.agent_action_names, ())
    with pytest.raises(ValueError, match="given twice"):
        make_market(items=3, extra_institutions=("courtesy", "courtesy"))


def test_vmaps_over_a_batch_with_two_institutions():
    env, params = make_market(items=3, view="abstract", reward="transitions",
                              extra_institutions=("courtesy",))
    batch = 8
    _, states = env.jit_batch_reset(jax.random.split(KEY, batch), params)
    actions = jax.random.randint(KEY, (batch, 2), 0, env.num_actions)
    _, states, reward, _, _, info = env.jit_batch_step(KEY, states, actions, params)
    assert reward.shape == (batch, 2)
    assert info["institutions"]["Courtesy"]["ns"].shape == (batch, 2)
    assert states.extra_ns[0].shape == (batch, 2)


def test_wrap_takes_extra_institutions_as_make_does():
    """``normrl.wrap(..., extras=...)`` from the setting files is the environment ``make``
    builds: the same steps, rewards and both institutions' norm states."""
    from normrl.envs.lattice import world_frame

    env, params, step, state = staged()
    files = "institutions/"
    wrapped = normrl.wrap(env.env, files + "market.yaml", files + "market-3.domain.yaml",
                          files + "market.grounding.yaml", labeling=world_frame,
                          reward="transitions",
                          extras=[(files + "courtesy.yaml",
                                   files + "courtesy-market.grounding.yaml")])
    mine = wrapped.make_params(inner=params.inner)
    ours, theirs = run(jax.jit(wrapped.step), mine, state, BUMPY), run(step, params, state, BUMPY)
    for (s1, r1, t1, i1), (s2, r2, t2, i2) in zip(ours, theirs):
        np.testing.assert_array_equal(r1, r2)
        assert t1 == t2
        for name in ("Market", "Courtesy"):
            np.testing.assert_array_equal(i1["institutions"][name]["ns"],
                                          i2["institutions"][name]["ns"])
    with pytest.raises(ValueError, match="extra groundings"):
        wrapped.make_params(inner=params.inner, extra_groundings=[None, None])
