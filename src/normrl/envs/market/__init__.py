"""The market world (Robby the buyer, Kobby the seller): see :mod:`normrl.envs.market.env`;
``Market-v0`` wrapped with its institutions is :func:`normrl.envs.market.make.make_market`
(or ``normrl.make("Market-v0")``)."""

from normrl.envs.market.env import ENV_ID, MarketEnv, market_domain
from normrl.envs.market.types import MarketParams, MarketState

__all__ = ["ENV_ID", "MarketEnv", "MarketParams", "MarketState", "market_domain"]
