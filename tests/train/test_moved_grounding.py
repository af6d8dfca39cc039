"""A policy moved to another environment takes that environment's default grounding unless
--goods says otherwise, and the evaluation's header names the grounding used."""

from __future__ import annotations

from normrl.train.cli import goods_grounding
from normrl.train.config import TrainConfig
from normrl.train.evaluate import config_for
from normrl.train.run import make_env

STORE = TrainConfig(env="Store3-v0", goods=("battery",), view="abstract")


def test_moving_to_the_yard_takes_the_yards_grounding():
    moved = config_for(STORE, env="FactoryYard-v0", institution=None, goods=None)
    assert moved.env == "FactoryYard-v0" and moved.goods == ()
    env, _ = make_env(moved)  # the store's battery would not ground in the yard
    assert goods_grounding(env, moved) == " or ".join(
        env.unwrapped.default_grounding().arts["Goods"])
    assert "battery" not in goods_grounding(env, moved)


def test_goods_given_or_the_same_env_keep_their_grounding():
    assert config_for(STORE, env="FactoryYard-v0", goods=("box2",)).goods == ("box2",)
    assert config_for(STORE, env="Store3-v0", goods=None).goods == ("battery",)
    assert config_for(STORE, env=None, goods=None).goods == ("battery",)
