"""The functional norm wrapper: an institution around any gymnax-style JAX environment.

    env = normrl.wrap(inner, "my.setting.yaml", labeling=labels, reward="adherence")
    params = env.make_params(inner=inner_params)
    obs, state = env.reset(key, params)
    obs, state, reward, terminated, truncated, info = env.step(key, state, action, params)

See :mod:`normrl.functional.core` (the wrapper), :mod:`normrl.functional.frame` (the typed frame)
and :mod:`normrl.functional.shield` (action masks from the institution, one step ahead).
"""

from normrl.functional.core import NormEnv, NormParams, NormState, ProtocolError, wrap
from normrl.functional.frame import Frame, FrameSpec, LabelingError
from normrl.functional.shield import Shield, Shielded, ShieldError

__all__ = ["Frame", "FrameSpec", "LabelingError", "NormEnv", "NormParams", "NormState",
           "ProtocolError", "Shield", "ShieldError", "Shielded", "wrap"]
