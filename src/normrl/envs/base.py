"""The functional environment protocol, as normrl's environments import it.

It is defined in :mod:`normrl.functional.base`, one layer below both the norm wrapper
(:mod:`normrl.functional.core`) and the environments, which are built on the wrapper.
"""

from normrl.functional.base import (  # noqa: F401 - re-exported
    Environment,
    Info,
    Obs,
    Params,
    ProtocolError,
    State,
    Wrapper,
    batch_step_autoreset,
    grounding_candidates,
    norm_info,
    sample_grounding,
    split_step,
    stack_groundings,
)
