"""The varied store: Store-v0 with per-episode variations (:mod:`.env` has the card)."""

from normrl.envs.varied_store.env import VariedStoreEnv
from normrl.envs.varied_store.types import VariedParams, VariedState

__all__ = ["VariedParams", "VariedState", "VariedStoreEnv"]
