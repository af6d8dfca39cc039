"""normrl environments: functional JAX worlds (gymnax style) whose episodes are monitored
against an institution. ``make(name, **params)`` returns ``(env, params)``; see
:mod:`normrl.envs.registry` and ``docs/environments.md``.

Importing this package does not import JAX; ``make`` and the environments do.
"""

from __future__ import annotations

from typing import Any

from normrl.envs.registry import ENV_IDS, make

__all__ = ["ENV_IDS", "Environment", "batch_step_autoreset", "make"]


def __getattr__(name: str) -> Any:
    if name in ("Environment", "batch_step_autoreset"):
        # lazy: keeps import normrl.envs free of JAX
        from normrl.functional import base

        return getattr(base, name)
    raise AttributeError(f"module 'normrl.envs' has no attribute '{name}'")
