"""The paper's experiments as data, and ``normrl reproduce`` to run them (see
docs/experiments.md)."""

from normrl.experiments.table import (EXPERIMENTS, SETTINGS, Experiment, Finding, Training,
                                      ZeroShot)

__all__ = ["EXPERIMENTS", "SETTINGS", "Experiment", "Finding", "Training", "ZeroShot"]
