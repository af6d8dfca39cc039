"""normrl: reinforcement-learning agents that learn to follow social norms.

Importing ``normrl`` is cheap: the parsers and the reference evaluator need only NumPy
and PyYAML; JAX is imported by the monitor, the rewards and the environments on first use.
"""

from __future__ import annotations

import importlib.util
import sys
from typing import Any

__version__ = "0.1.0"

from normrl.domain import Domain, load_domain
from normrl.errors import (
    DomainError,
    GroundingError,
    NormrlError,
    QualifierError,
    SpecError,
    TrajectoryError,
)
from normrl.grounding import Grounding, GroundingMasks, load_grounding
from normrl.institution import (
    Institution,
    Norm,
    Triple,
    load_institution,
    parse_institution,
)
from normrl.semantics.qualifiers import (
    Qualifier,
    register_qualifier,
    registered_qualifiers,
)
from normrl.setting import Setting, load_setting

_LAZY = {
    "Monitor": ("normrl.monitor", "Monitor"),
    "MonitorState": ("normrl.monitor", "MonitorState"),
    "read_trajectory": ("normrl.semantics.timeline", "read_trajectory"),
    "Timeline": ("normrl.semantics.timeline", "Timeline"),
    "verify": ("normrl.verification", "verify"),
    "rewards": ("normrl.rewards", None),
    "make": ("normrl.envs.registry", "make"),
    "envs": ("normrl.envs", None),
    "wrap": ("normrl.functional.core", "wrap"),
    "Frame": ("normrl.functional.frame", "Frame"),
    "FrameSpec": ("normrl.functional.frame", "FrameSpec"),
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        module_name, attribute = _LAZY[name]
        module = importlib.import_module(module_name)
        return module if attribute is None else getattr(module, attribute)
    raise AttributeError(f"module 'normrl' has no attribute '{name}'")


__all__ = [
    "Domain",
    "DomainError",
    "Frame",
    "FrameSpec",
    "Grounding",
    "GroundingError",
    "GroundingMasks",
    "Institution",
    "Monitor",
    "MonitorState",
    "Norm",
    "NormrlError",
    "Qualifier",
    "QualifierError",
    "Setting",
    "SpecError",
    "Timeline",
    "TrajectoryError",
    "Triple",
    "envs",
    "load_domain",
    "load_grounding",
    "load_institution",
    "load_setting",
    "make",
    "parse_institution",
    "read_trajectory",
    "register_qualifier",
    "registered_qualifiers",
    "rewards",
    "verify",
    "wrap",
]


def _register_gymnasium() -> None:
    try:
        # lazy: keeps the gym extra optional
        from normrl.adapters.gymnasium import register_envs
    except ImportError:  # gymnasium is optional: pip install normrl[gym]
        return
    register_envs()


class _RegisterWithGymnasium:
    """``gymnasium.make("normrl/Store-v0")`` works after ``import normrl`` without making
    ``import normrl`` import gymnasium (a quarter of a second): the ids are registered now
    if gymnasium is loaded, else when it is. This finder sits on ``sys.meta_path`` until
    gymnasium is imported, and then has gymnasium's own loader register the ids after
    running gymnasium's ``__init__``; it answers no other import."""

    def find_spec(self, fullname: str, path: Any = None, target: Any = None) -> Any:
        if fullname != "gymnasium":
            return None
        sys.meta_path.remove(self)
        spec = importlib.util.find_spec(fullname)
        loader = getattr(spec, "loader", None)
        if loader is not None and hasattr(loader, "exec_module"):
            run = loader.exec_module

            def exec_module(module: Any) -> None:
                run(module)
                _register_gymnasium()

            loader.exec_module = exec_module
        return spec


if "gymnasium" in sys.modules:
    _register_gymnasium()
elif not any(isinstance(f, _RegisterWithGymnasium) for f in sys.meta_path):
    sys.meta_path.insert(0, _RegisterWithGymnasium())
