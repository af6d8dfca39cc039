"""The observation space a norm wrapper exposes: the environment's, with one one-hot (n, f, v)
per norm, and the observations in it."""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

NORMS_KEY = "norms"
"""The key ``observe_norms`` adds to a Dict observation."""


def norm_observation_space(space: gymnasium.Space, num_norms: int) -> spaces.Space:
    """``space`` with one one-hot (n, f, v) per norm: appended to a 1-D Box, or under the key
    ``"norms"`` of a Dict."""
    norms = spaces.Box(0.0, 1.0, shape=(3 * num_norms,), dtype=np.float32)
    if isinstance(space, spaces.Dict):
        if NORMS_KEY in space.spaces:
            raise ValueError(f"observe_norms adds the key '{NORMS_KEY}' to the Dict observation, "
                             "which already has one; rename it with an ObservationWrapper first")
        return spaces.Dict({**space.spaces, NORMS_KEY: norms})
    if not isinstance(space, spaces.Box) or len(space.shape) != 1:
        raise ValueError(f"observe_norms needs a 1-D Box or a Dict observation space, got "
                         f"{space}; wrap the environment in gymnasium.wrappers."
                         "FlattenObservation first (it flattens Box, Discrete, MultiDiscrete, "
                         "Tuple and Dict spaces into a 1-D Box)")
    dtype = space.dtype if np.issubdtype(space.dtype, np.floating) else np.float32
    low = np.concatenate([space.low.astype(dtype), np.zeros(3 * num_norms, dtype)])
    high = np.concatenate([space.high.astype(dtype), np.ones(3 * num_norms, dtype)])
    return spaces.Box(low, high, dtype=dtype)


def with_norms(space: gymnasium.Space, obs: Any, one_hot: np.ndarray, batched: bool = False) -> Any:
    """``obs`` with the norms' one-hot, as :func:`norm_observation_space` describes it."""
    if isinstance(space, spaces.Dict):
        return {**obs, NORMS_KEY: one_hot}
    flat = np.asarray(obs, dtype=space.dtype)
    flat = flat.reshape(len(one_hot), -1) if batched else flat.ravel()
    return np.concatenate([flat, one_hot.astype(space.dtype)], axis=-1)
