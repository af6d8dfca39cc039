"""Trajectories as runs of identical frames (the paper's interval representation).

A trajectory file is JSON lines, one object per step, each class listing its true atoms;
a class left out is all false:

    {"active": [["robby", "pick"]], "used": [["robby", "pick", "battery"]]}

It is stored as the table of distinct frames plus, for each run of equal consecutive
steps, which frame it repeats and for how long, so a long trajectory that mostly repeats
itself costs memory per change, not per step.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from normrl.domain import Domain
from normrl.errors import TrajectoryError, did_you_mean, expected_one_of

Frame = Mapping[str, np.ndarray]


@dataclass(frozen=True)
class Timeline:
    domain: Domain
    table: dict[str, np.ndarray]  # class -> bool[U, ...]: the distinct frames
    run_frame: np.ndarray  # int32[R]: the frame each run repeats
    run_length: np.ndarray  # int64[R]: its number of steps

    @property
    def steps(self) -> int:
        return int(self.run_length.sum())

    @property
    def run_start(self) -> np.ndarray:
        return np.concatenate([[0], np.cumsum(self.run_length)[:-1]]).astype(np.int64)

    def frame_ids(self) -> np.ndarray:
        """int32[T]: the distinct frame of every step."""
        return np.repeat(self.run_frame, self.run_length).astype(np.int32)

    def frame(self, t: int) -> dict[str, np.ndarray]:
        frame_id = self.frame_ids()[t]
        return {cls: values[frame_id] for cls, values in self.table.items()}

    def frames(self) -> list[dict[str, np.ndarray]]:
        return [{cls: values[i] for cls, values in self.table.items()} for i in self.frame_ids()]

    @classmethod
    def from_frames(cls, domain: Domain, frames: Sequence[Frame]) -> Timeline:
        builder = _Builder(domain)
        for frame in frames:
            builder.add(_complete(domain, frame))
        return builder.build()


def _complete(domain: Domain, frame: Frame) -> dict[str, np.ndarray]:
    full = domain.empty_frame()
    for cls, values in frame.items():
        full[cls] = np.asarray(values, dtype=bool).reshape(domain.shape(cls))
    return full


class _Builder:
    def __init__(self, domain: Domain):
        self.domain = domain
        self.ids: dict[bytes, int] = {}
        self.distinct: list[dict[str, np.ndarray]] = []
        self.run_frame: list[int] = []
        self.run_length: list[int] = []

    def add(self, frame: dict[str, np.ndarray], repeat: int = 1) -> int:
        key = b"".join(np.packbits(frame[cls]).tobytes() for cls in self.domain.classes)
        frame_id = self.ids.get(key)
        if frame_id is None:
            frame_id = self.ids[key] = len(self.distinct)
            self.distinct.append(frame)
        self.extend(frame_id, repeat)
        return frame_id

    def extend(self, frame_id: int, repeat: int = 1) -> None:
        if self.run_frame and self.run_frame[-1] == frame_id:
            self.run_length[-1] += repeat
        else:
            self.run_frame.append(frame_id)
            self.run_length.append(repeat)

    def build(self) -> Timeline:
        table = {cls: np.stack([f[cls] for f in self.distinct]) if self.distinct
                 else np.zeros((0, *self.domain.shape(cls)), dtype=bool)
                 for cls in self.domain.classes}
        return Timeline(self.domain, table, np.asarray(self.run_frame, dtype=np.int32),
                        np.asarray(self.run_length, dtype=np.int64))


def frame_from_atoms(domain: Domain, record: object, path: str = "<trajectory>",
                     line: int | None = None) -> dict[str, np.ndarray]:
    """One trajectory line (already decoded JSON) as a frame; errors name path and line."""
    def fail(message: str) -> TrajectoryError:
        return TrajectoryError(message, path, line)

    if not isinstance(record, dict):
        raise fail("expected a JSON object mapping classes to atoms, e.g. "
                   f'{{"active": [["agent", "behavior"]]}}, got {_json_kind(record)}')
    frame = domain.empty_frame()
    for cls, atoms in record.items():
        signature = domain.classes.get(cls)
        if signature is None:
            raise fail(f"unknown class '{cls}'{did_you_mean(cls, domain.classes)}; "
                       f"{expected_one_of(domain.classes)}")
        if not isinstance(atoms, list):
            raise fail(f"class '{cls}' must list its true atoms, e.g. [[{', '.join(signature)}]]")
        for atom in atoms:
            if not isinstance(atom, list) or len(atom) != len(signature):
                raise fail(f"an atom of '{cls}' is [{', '.join(signature)}] "
                           f"({len(signature)} name{'' if len(signature) == 1 else 's'}), got "
                           f"{json.dumps(atom)}")
            index = []
            for kind, name in zip(signature, atom):
                names = domain.names(kind)
                if not isinstance(name, str):
                    raise fail(f"expected {kind} names as strings in '{cls}', got "
                               f"{json.dumps(name)}")
                if name not in names:
                    raise fail(f"unknown {kind} {json.dumps(name)} in '{cls}'"
                               f"{did_you_mean(name, names)}; {expected_one_of(names)}")
                index.append(names.index(name))
            frame[cls][tuple(index)] = True
    return frame


def read_trajectory(path: str | Path, domain: Domain, progress: bool | None = None) -> Timeline:
    """Read a JSON-lines trajectory. ``progress``: a bar on stderr (None: for big files on a tty)."""
    path = str(path)
    try:
        size = os.path.getsize(path)
        handle = open(path, "rb")  # noqa: SIM115 - closed below
    except OSError as exc:
        raise TrajectoryError(f"cannot read file: {exc.strerror or exc}", path) from None
    builder = _Builder(domain)
    text_ids: dict[bytes, int] = {}
    previous: bytes | None = None
    bar = _progress_bar(size, progress)
    try:
        with handle:
            for number, raw in enumerate(handle, start=1):
                if bar is not None and number % 65536 == 0:
                    bar.update(handle.tell() - bar.n)
                text = raw.strip()
                if not text:
                    continue
                if text == previous:  # the common case in long trajectories: nothing changed
                    builder.extend(builder.run_frame[-1])
                    continue
                previous = text
                frame_id = text_ids.get(text)
                if frame_id is not None:
                    builder.extend(frame_id)
                    continue
                record = _decode(raw, text, path, number)
                frame = frame_from_atoms(domain, record, path, number)
                if len(text_ids) < 100_000:
                    text_ids[text] = builder.add(frame)
                else:
                    builder.add(frame)
    except TrajectoryError:
        if bar is not None:  # clear the bar first, so the error gets a line of its own
            bar.close()
        raise
    if bar is not None:
        bar.update(size - bar.n)
        bar.close()
    return builder.build()


def _decode(raw: bytes, text: bytes, path: str, number: int) -> object:
    """One line's JSON; errors give the line and, where known, the column in the file."""
    indent = len(raw) - len(raw.lstrip())  # ``text`` is stripped, columns count from ``raw``
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise TrajectoryError(f"malformed JSON: {exc.msg}; expected one JSON object per line",
                              path, number, indent + exc.colno) from None
    except UnicodeDecodeError as exc:
        raise TrajectoryError(f"not UTF-8 text (invalid byte 0x{text[exc.start]:02x})", path,
                              number, indent + exc.start + 1) from None
    except (ValueError, RecursionError) as exc:  # absurd numbers or nesting that json refuses
        raise TrajectoryError(f"malformed JSON: {exc}; expected one JSON object per line",
                              path, number) from None


def _json_kind(value: object) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return "a number"
    return {str: "a string", list: "an array"}.get(type(value), type(value).__name__)


def _progress_bar(size: int, progress: bool | None):
    if progress is False or (progress is None and size < 8 << 20):
        return None

    return tqdm(total=size, unit="B", unit_scale=True, desc="reading", leave=False,
                disable=None if progress is None else False)


def write_trajectory(path: str | Path, domain: Domain, frames: Iterable[Frame]) -> None:
    """Write frames as JSON lines (atomically: a temporary file renamed into place)."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", encoding="utf-8") as out:
        for frame in frames:
            out.write(json.dumps(frame_to_atoms(domain, frame)) + "\n")
    os.replace(tmp, path)


def frame_to_atoms(domain: Domain, frame: Frame) -> dict[str, list[list[str]]]:
    record: dict[str, list[list[str]]] = {}
    for cls, signature in domain.classes.items():
        values = np.asarray(frame.get(cls, np.zeros(domain.shape(cls), dtype=bool)))
        atoms = [[domain.names(kind)[i] for kind, i in zip(signature, index)]
                 for index in zip(*np.nonzero(values))]
        if atoms:
            record[cls] = atoms
    return record
