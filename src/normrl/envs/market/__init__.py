"""The market world (Robby the buyer, Kobby the seller): see :mod:`normrl.envs.market.env`."""

from normrl.envs.market.env import ENV_ID, MarketEnv, market_domain
from normrl.envs.market.make import make_market
from normrl.envs.market.types import MarketParams, MarketState

__all__ = ["ENV_ID", "MarketEnv", "MarketParams", "MarketState", "make_market", "market_domain"]
