"""Errors that point at the user's file.

Every problem with user input (an institution, domain, grounding, trajectory or CLI
argument) is raised as a :class:`NormrlError` subclass that knows the file, line and
column it comes from, so the CLI can print it as one ``file:line:col: message`` line.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable


# the exit status of every ``normrl`` command: 0 and 1 are verdicts (verify) or success (the
# other commands); 2 (bad input) and 3 (a bug) are never verdicts
EXIT_ADHERES, EXIT_DOES_NOT_ADHERE, EXIT_BAD_INPUT, EXIT_INTERNAL_ERROR = 0, 1, 2, 3

class NormrlError(Exception):
    """A user-facing error with an optional source location (lines and columns count from 1)."""

    def __init__(self, message: str, path: str | None = None, line: int | None = None,
                 column: int | None = None):
        message = _one_line(message)
        super().__init__(message)
        self.message = message
        self.path = path
        self.line = line
        self.column = column

    def __str__(self) -> str:
        where = [str(part) for part in (self.path, self.line, self.column) if part is not None]
        return f"{':'.join(where)}: {self.message}" if where else self.message


def _one_line(text: str) -> str:
    """``text`` with every line break or other unprintable character (which a quoted piece of
    a user's file may hold) written as an escape, so the error stays one line."""
    if text.isprintable():
        return text
    return "".join(ch if ch.isprintable() else repr(ch)[1:-1] for ch in text)


class SpecError(NormrlError):
    """An institution file is malformed or refers to something it does not declare."""


class DomainError(NormrlError):
    """A domain file is malformed."""


class GroundingError(NormrlError):
    """A grounding names unknown entities or is not admissible."""


class TrajectoryError(NormrlError):
    """A trajectory (JSON lines) is malformed or names unknown entities."""


class LabelingError(TrajectoryError):
    """A labeling function returned something that is not a frame of the domain, or (in the
    functional wrapper) cannot be traced. The Gymnasium-side wrappers and the functional
    wrapper raise this one class."""


class QualifierError(NormrlError):
    """A qualifier definition is invalid or clashes with a registered one."""


def did_you_mean(name: str, candidates: Iterable[str]) -> str:
    """A ' (did you mean 'x'?)' suffix for the nearest candidate, or ''."""
    candidates = list(candidates)
    close = difflib.get_close_matches(name, candidates, n=1, cutoff=0.6)
    if not close:
        lowered = {c.lower(): c for c in candidates}
        if name.lower() in lowered:
            close = [lowered[name.lower()]]
    return f" (did you mean '{close[0]}'?)" if close else ""


def expected_one_of(candidates: Iterable[str]) -> str:
    names = sorted(candidates)
    return "expected one of " + listed(names) if names else "nothing is declared"


LISTED = 30  # names an error lists before it says how many more there are


def listed(names: Iterable[str]) -> str:
    """``a, b, c``; a long list ends with '... and N more', so an error stays readable."""
    names = list(names)
    shown = ", ".join(names[:LISTED])
    return shown if len(names) <= LISTED else f"{shown}, ... and {len(names) - LISTED} more"


class NormrlWarning(UserWarning):
    """Something in a user's files was repaired or dropped (a damaged metrics row, say); the
    CLI prints it as one ``normrl: warning:`` line."""
