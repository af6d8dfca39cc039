"""The store world (Robby): see :mod:`normrl.envs.store.env` for the environment card."""

from normrl.envs.store.env import StoreEnv, store_domain
from normrl.envs.store.types import StoreParams, StoreState

__all__ = ["StoreEnv", "StoreParams", "StoreState", "store_domain"]
