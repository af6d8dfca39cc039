"""Training: the JAX PPO trainer, its configuration, checkpoints, metrics and evaluation.

    runners, metrics = normrl.train.train(env, env_params, TrainConfig(...), seeds=2)

trains any functional environment (:func:`normrl.wrap` puts an institution around one);
``normrl.train.PPO`` is the trainer class.
"""

from __future__ import annotations

import importlib
from typing import Any

_LAZY = {"PPO": "normrl.train.ppo", "train": "normrl.train.trainer",
         "TrainConfig": "normrl.train.config"}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'normrl.train' has no attribute '{name}'")
