"""The factory yard (Forky): see :mod:`normrl.envs.factory_yard.env` for the card."""

from normrl.envs.factory_yard.env import FactoryYardEnv, factory_domain
from normrl.envs.factory_yard.types import FactoryParams, FactoryState

__all__ = ["FactoryParams", "FactoryState", "FactoryYardEnv", "factory_domain"]
