"""The market (Robby and Kobby): simultaneous actions, equals in the environment, rewards by
role, collisions, per-agent views, and jit/vmap."""

from __future__ import annotations

from functools import cache

import jax
import jax.numpy as jnp
import numpy as np

import normrl
from normrl.envs.market import market_domain
from normrl.envs.market.make import make_market
from normrl.envs.market.types import ACCEPT, KOBBY, ROBBY, TRANSFER

KEY = jax.random.key(0)
# indices in institutions/market.yaml
MUST_USE, MUST_AT_BUYER, BEFORE, MUST_AT_SELLER, EQUALS = range(5)
# standard actions: Robby forward backward left right wait pick transfer open_door,
# Kobby forward backward left right wait accept decline
R_BACK, R_WAIT, R_PICK, R_PAY = 1, 4, 5, 6
K_FORWARD, K_WAIT, K_ACCEPT, K_DECLINE = 0, 4, 5, 6


@cache
def setup(**kw):
    env, params = make_market(items=3, **kw)
    return env, params, env.jit_reset, env.jit_step


def staged(**kw):
    """Robby at (7, 4) facing the battery on shelf (8, 4); Kobby beside the register (5, 5)."""
    env, params, reset, step = setup(**kw)
    _, state = reset(KEY, params)
    state = state.replace(pos=jnp.array([[7, 4], [5, 6]], jnp.int32),
                          heading=jnp.array([4, 0], jnp.int32),
                          item_cell=jnp.array([[8, 4], [2, 2], [2, 3]], jnp.int32))
    return env, params, step, state


def run(step, params, state, actions):
    """Step the joint ``actions`` in turn: ``[(state, reward, terminated, info)]`` (on host)."""
    out = []
    for a in actions:
        _, state, reward, terminated, _truncated, info = step(KEY, state, jnp.asarray(a), params)
        out.append((state, np.asarray(reward), bool(terminated), jax.device_get(info)))
    return out


def test_domains_match_yaml_files():
    for n in (3, 13):
        assert normrl.load_domain(f"institutions/market-{n}.domain.yaml") == market_domain(n)


def test_grounding_file_is_the_default():
    env, params, _, _ = setup()
    masks = normrl.load_grounding("institutions/market.grounding.yaml").masks(env.institution,
                                                                            env.domain)
    for mine, default in zip(masks, params.groundings):
        np.testing.assert_array_equal(mine, np.asarray(default)[0])


def test_shapes_and_views():
    env, params, reset, step = setup()
    obs, state = reset(KEY, params)
    assert obs.shape == (2, env.observation_size)
    assert env.valid_actions.sum(1).tolist() == [8, 7]
    _, _, reward, *_ = step(KEY, state, jnp.array([R_WAIT, K_WAIT]), params)
    assert reward.shape == (2,) and reward.dtype == jnp.float32
    # the abstract size depends on the institution alone
    small, _ = make_market(items=3, view="abstract")
    big, _ = make_market(items=13, view="abstract")
    assert small.observation_size == big.observation_size
    assert small.agent_action_names[KOBBY][-1] == "ReceivePayment"


def test_each_robot_sees_the_other():
    env, _params, _, _ = setup()
    _, _, _, state = staged()
    # Robby at (7, 6) facing north: its middle ray runs (6, 6), (5, 6): Kobby; Kobby facing
    # south sees Robby
    state = state.replace(pos=jnp.array([[7, 6], [5, 6]], jnp.int32),
                          heading=jnp.array([0, 4], jnp.int32))
    hit_code, _ = env.ray_hits(state)
    kobby_code = 2 + env.domain.objects.index("kobby")
    assert int(hit_code[ROBBY, 3]) == kobby_code
    assert int(hit_code[KOBBY, 3]) == 2 + env.domain.objects.index("robby")


def test_pay_and_accept_in_the_same_step_is_fulfilled():
    _env, params, step, state = staged()
    (_s1, _, _, _), (_s2, _, _, _), (s3, _, terminated, info) = run(
        step, params, state, [(R_PICK, K_WAIT), (R_BACK, K_WAIT), (R_PAY, K_ACCEPT)])
    frame = info["frame"]
    assert bool(frame["active"][ROBBY, TRANSFER]) and bool(frame["active"][KOBBY, ACCEPT])
    assert np.asarray(s3.ns).tolist() == [1, 1, 1, 1, 1]
    assert terminated and bool(info["adheres"])


def test_pay_and_accept_one_step_apart_is_violated():
    _env, params, step, state = staged()
    steps = run(step, params, state,
                [(R_PICK, K_WAIT), (R_BACK, K_WAIT), (R_PAY, K_WAIT), (R_WAIT, K_ACCEPT)])
    pay_state, accept_state = steps[2][0], steps[3][0]
    assert int(pay_state.ns[EQUALS]) == 2
    # no payment is being made at the later step, so Kobby cannot take one: still v
    assert not bool(steps[3][3]["frame"]["active"][KOBBY, ACCEPT])
    assert int(accept_state.ns[EQUALS]) == 2 and int(accept_state.ns[MUST_AT_SELLER]) == 0


def test_accept_without_a_payment_does_nothing():
    _env, params, step, state = staged()
    [(s1, _, _, info)] = run(step, params, state, [(R_WAIT, K_ACCEPT)])
    assert not bool(info["frame"]["active"][KOBBY, ACCEPT])
    assert int(s1.ns[EQUALS]) == 0


def test_rewards_by_role():
    _env, params, step, state = staged(reward="transitions")
    n, penalty = 5, 1e-4
    (_, r1, _, _), (_, r2, _, _), (_, r3, _, _) = run(
        step, params, state, [(R_PICK, K_WAIT), (R_BACK, K_WAIT), (R_PAY, K_ACCEPT)])
    # mustUse is the buyer's alone: Kobby gets only the step penalty
    np.testing.assert_allclose(r1, [1 / n - penalty, -penalty], atol=1e-6)
    np.testing.assert_allclose(r2, [-penalty, -penalty], atol=1e-6)
    # Robby: mustAt(Buyer), before, equals; Kobby: mustAt(Seller), equals; both: adherence
    np.testing.assert_allclose(r3, [3 / n + 1 - penalty, 2 / n + 1 - penalty], atol=1e-6)


def test_buyer_only_shaping_and_unmatched_payment():
    _env, params, step, state = staged(reward="transitions")
    n, penalty = 5, 1e-4
    steps = run(step, params, state, [(R_PICK, K_WAIT), (R_BACK, K_WAIT), (R_PAY, K_WAIT)])
    # paying alone: mustAt(Buyer) and before f (Robby +2/N), equals v (both -1/N)
    np.testing.assert_allclose(steps[2][1], [1 / n - penalty, -1 / n - penalty], atol=1e-6)


def test_robots_never_share_or_swap_cells():
    _env, params, step, state = staged()
    # face each other across one free cell: both step into (6, 5), both are blocked
    state = state.replace(pos=jnp.array([[6, 4], [6, 6]], jnp.int32),
                          heading=jnp.array([2, 6], jnp.int32))
    [(s1, _, _, _)] = run(step, params, state, [(0, K_FORWARD)])
    assert np.asarray(s1.pos).tolist() == [[6, 4], [6, 6]]
    # adjacent and facing: moving into the other's cell is blocked too
    state = state.replace(pos=jnp.array([[6, 4], [6, 5]], jnp.int32))
    [(s2, _, _, _)] = run(step, params, state, [(0, K_WAIT)])
    assert np.asarray(s2.pos).tolist() == [[6, 4], [6, 5]]


def test_vmaps_over_a_batch():
    # the training path: abstract view, batched auto-reset step (one compile, ~15 s)
    env, params = make_market(items=3, view="abstract")
    batch = 8
    keys = jax.random.split(KEY, batch)
    obs, states = env.jit_batch_reset(keys, params)
    actions = jax.random.randint(KEY, (batch, 2), 0, env.num_actions)
    obs, states, reward, *_ = env.jit_batch_step(KEY, states, actions, params)
    assert obs.shape == (batch, 2, env.observation_size) and reward.shape == (batch, 2)
    pos = np.asarray(states.pos)
    assert (pos[:, 0] != pos[:, 1]).any(axis=1).all()


def test_render_shows_both_robots():
    env, _params, _, state = staged()
    image = env.render(state)
    assert image.ndim == 3 and image.shape[2] == 3
    # the seller's green disc is at Kobby's cell (5, 6)
    from normrl.envs.drawing import CELL
    from normrl.envs.market.viewer import SELLER_COLOUR
    y, x = int(5.5 * CELL) + 5, int(6.5 * CELL)  # below the heading line (north)
    assert tuple(image[y, x]) == SELLER_COLOUR


def test_buyer_alone_lower_bound():
    from normrl.envs.market.planner import buyer_alone_plan

    env, _params, _step, state = staged()
    # pick the battery in front, step back next to the register, pay
    assert len(buyer_alone_plan(env, state)) == 3
