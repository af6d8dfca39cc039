"""Abstract views: one layout for every domain the institution is grounded in."""

from __future__ import annotations

import jax
import pytest

from normrl.envs.registry import ENV_IDS, make

SETUPS = (("Store3-v0", {}), ("Store-v0", {}), ("FactoryYard-v0", {}))


@pytest.mark.parametrize("institution,size", [("store-basic", 54), ("store", 64)])
def test_abstract_layout_is_identical_across_setups(institution, size):
    shapes, actions = set(), set()
    for name, kw in SETUPS:
        env, params = make(name, institution=institution, view="abstract", **kw)
        obs, _ = jax.eval_shape(env.reset, jax.random.key(0), params)
        shapes.add(obs.shape)
        actions.add(env.action_names)
    assert shapes == {(size,)}
    assert len(actions) == 1


def test_standard_size_grows_with_the_domain():
    sizes = {name: make(name)[0].observation_size for name in ENV_IDS}
    assert sizes["Store-v0"] > sizes["Store3-v0"]
    assert sizes["Store-v0"] == 168


def test_abstract_tags_follow_the_grounding():
    """Re-grounding Goods moves the 'Goods' tag from the battery to the drill (Exp. 3 A)."""
    from normrl.envs import views

    for goods, obj in (("battery", 0), ("drill", 1)):
        env, params = make("Store-v0", view="abstract", goods=goods)
        masks = jax.tree_util.tree_map(lambda m: m[0], params.groundings)
        table = views.tag_table("abstract", masks, env._is_item, env.num_arts)
        assert table[2 + obj, 0] == 1.0  # Goods
        assert table[2 + (1 - obj), 2] == 1.0  # the other one is "other item"
        assert table[2 + env.register_obj, 1] == 1.0 and table[1, 3] == 1.0  # PayPlace, obstacle


def test_abstract_actions_map_acts_through_the_grounding():
    from normrl.envs import views

    env, params = make("FactoryYard-v0", institution="store", view="abstract")
    masks = jax.tree_util.tree_map(lambda m: m[0], params.groundings)
    behaviors = views.action_behaviors("abstract", masks, env._can, (0, 1, 2, 3, 4))
    assert [env.domain.behaviors[b] for b in behaviors] == [
        "forward", "backward", "left", "right", "wait", "lift", "leave", "open_gate"]


def test_unknown_names_are_refused():
    with pytest.raises(ValueError, match="unknown environment"):
        make("Shop-v0")
    with pytest.raises(ValueError, match="view"):
        make("Store-v0", view="abstracted")
    with pytest.raises(ValueError, match="num_items"):
        make("Store-v0", items=5)


@pytest.mark.parametrize("name", ["Store3-v0", "FactoryYard-v0", "Market-v0"])
@pytest.mark.parametrize("view", ["standard", "abstract"])
def test_observe_at_appends_the_at_relation_and_nothing_else(name, view):
    import numpy as np

    env, params = make(name, view=view)
    env_at, params_at = make(name, view=view, observe_at=True)
    plain, _ = env.reset(jax.random.key(3), params)
    with_at, _ = env_at.reset(jax.random.key(3), params_at)
    size = env.observation_size
    extra = env_at.observation_size - size
    assert extra == (len(env.domain.objects) if view == "standard" else env.num_arts + 1)
    np.testing.assert_array_equal(np.asarray(with_at)[..., :size], np.asarray(plain))
    assert set(np.unique(np.asarray(with_at)[..., size:])) <= {0.0, 1.0}


def test_observe_at_tells_paying_from_two_cells_from_paying_at_the_register():
    import numpy as np

    from normrl.envs.store.generator import FREE

    env, params = make("Store3-v0", view="abstract", observe_at=True)
    _, state = env.reset(jax.random.key(0), params)
    register = np.asarray(env._fixed_cells[0])
    pay_place = env.institution.arts.index("PayPlace")
    per_art = env.num_arts + 1
    seen = {}
    for cell in np.argwhere(np.asarray(env._base) == FREE):
        distance = int(np.abs(cell - register).max())
        if distance in (1, 2) and distance not in seen:
            obs = np.asarray(env.observe(state.replace(pos=jax.numpy.asarray(cell, jax.numpy.int32)),
                                         params))
            near, at = obs[-3 * per_art:-2 * per_art], obs[-per_art:]
            seen[distance] = (near[pay_place], at[pay_place])
    assert seen == {1: (1.0, 1.0), 2: (1.0, 0.0)}
