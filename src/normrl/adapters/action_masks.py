"""The shield for Gymnasium environments that cannot be simulated: the user's
``predict(obs, action, info, env) -> atoms`` says what each action would make true (the
atoms in the labeling function's format), the monitor is run one step ahead on each
prediction, and :meth:`NormWrapper.action_masks` (what sb3-contrib's ``MaskablePPO`` calls)
masks the actions after which a norm would enter v. Where every action would violate, all
are allowed and ``NormWrapper.shield_fallbacks`` counts the step.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from gymnasium import spaces

from normrl.errors import NormrlError
from normrl.semantics.reference import VIOLATED

Predict = Callable[[Any, Any, dict, Any], Mapping[str, Any]]


class ActionMaskError(NormrlError):
    """``action_masks`` was asked of a wrapper that cannot predict its actions' steps."""


def predicted_action_masks(wrapper: Any) -> np.ndarray:
    """bool[n]: the actions of ``wrapper``'s Discrete action space after which, by
    ``wrapper.predict``, no norm would be violated (all of them if none is safe)."""
    name = type(wrapper.env.unwrapped).__name__
    if wrapper.predict is None:
        raise ActionMaskError(f"action_masks() on {name} needs predict(obs, action, info, env) "
                              "-> atoms: a Gymnasium environment cannot be simulated one step "
                              "ahead, so NormWrapper(..., predict=...) must say what each "
                              "action would make true")
    space = wrapper.action_space
    if not isinstance(space, spaces.Discrete):
        raise ActionMaskError(f"action_masks() needs a Discrete action space; {name} has {space}")
    if wrapper._node is None or wrapper._last is None:
        raise RuntimeError("call reset() before action_masks()")
    obs, info = wrapper._last
    core = wrapper.core
    after = []
    for action in range(space.start, space.start + space.n):
        atoms = wrapper.predict(obs, action, info, wrapper.env)
        key = core.key(wrapper.predict, atoms, wrapper._t, wrapper.episode)
        after.append(wrapper._advance(key)[1][0])  # the wrapper's own node stays as it is
    ns, before = np.stack(after), np.asarray(wrapper._ns)
    allowed = ~np.any((ns == VIOLATED) & (before != VIOLATED), axis=-1)
    if not allowed.any():
        wrapper.shield_fallbacks += 1
        allowed[:] = True
    return allowed
