"""A minimal TensorBoard event-file writer for scalars (no TensorFlow, no protobuf package).

Each record is ``uint64 length, uint32 masked crc32c(length), Event proto bytes, uint32
masked crc32c(data)``; an ``Event`` carries wall_time (field 1, double), step (field 2,
int64) and either file_version (field 3) or a ``Summary`` (field 5) of ``Value`` s with a
tag (field 1) and simple_value (field 2, float).
"""

from __future__ import annotations

import socket
import struct
import time
from pathlib import Path

_CRC_TABLE = []
for _n in range(256):
    _c = _n
    for _ in range(8):
        _c = (_c >> 1) ^ 0x82F63B78 if _c & 1 else _c >> 1
    _CRC_TABLE.append(_c)


def crc32c(data: bytes) -> int:
    crc = 0xFFFFFFFF
    for byte in data:
        crc = _CRC_TABLE[(crc ^ byte) & 0xFF] ^ (crc >> 8)
    return crc ^ 0xFFFFFFFF


def _masked(crc: int) -> int:
    return ((((crc >> 15) | (crc << 17)) & 0xFFFFFFFF) + 0xA282EAD8) & 0xFFFFFFFF


def _varint(value: int) -> bytes:
    out = bytearray()
    while True:
        bits = value & 0x7F
        value >>= 7
        if value:
            out.append(bits | 0x80)
        else:
            out.append(bits)
            return bytes(out)


def _field(number: int, wire: int) -> bytes:
    return _varint((number << 3) | wire)


def _length_delimited(number: int, payload: bytes) -> bytes:
    return _field(number, 2) + _varint(len(payload)) + payload


def _event(step: int, wall_time: float, body: bytes) -> bytes:
    return _field(1, 1) + struct.pack("<d", wall_time) + _field(2, 0) + _varint(step) + body


def encode_scalars(step: int, scalars: dict[str, float], wall_time: float) -> bytes:
    values = b"".join(
        _length_delimited(1, _length_delimited(1, tag.encode()) + _field(2, 5)
                          + struct.pack("<f", float(value)))
        for tag, value in scalars.items())
    return _event(step, wall_time, _length_delimited(5, values))


def _record(data: bytes) -> bytes:
    header = struct.pack("<Q", len(data))
    return (header + struct.pack("<I", _masked(crc32c(header))) + data
            + struct.pack("<I", _masked(crc32c(data))))


class SummaryWriter:
    """Appends scalar events to ``directory/events.out.tfevents.<time>.<host>``."""

    def __init__(self, directory: str | Path):
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        now = time.time()
        self.path = directory / f"events.out.tfevents.{int(now)}.{socket.gethostname()}"
        self._file = open(self.path, "ab")  # noqa: SIM115 - closed in close()
        version = _length_delimited(3, b"brain.Event:2")
        self._file.write(_record(_event(0, now, version)))

    def scalars(self, step: int, scalars: dict[str, float]) -> None:
        self._file.write(_record(encode_scalars(step, scalars, time.time())))
        self._file.flush()

    def close(self) -> None:
        self._file.close()


def read_scalars(path: str | Path) -> list[tuple[int, str, float]]:
    """(step, tag, value) of every scalar in an event file, checking every CRC."""
    data = Path(path).read_bytes()
    out = []
    for offset, body in _records(data):
        if body is None:
            raise ValueError(f"bad CRC or truncated record in {path} at byte {offset}")
        out.extend(_decode_scalars(body))
    return out


def _records(data: bytes):
    """(offset, body) of each record; body None for a record that is cut short or fails its
    CRC, after which nothing more is read."""
    offset = 0
    while offset < len(data):
        header = data[offset:offset + 8]
        end = offset + 16 + (struct.unpack("<Q", header)[0] if len(header) == 8 else 0)
        if len(header) < 8 or end > len(data):
            yield offset, None
            return
        (header_crc,) = struct.unpack("<I", data[offset + 8:offset + 12])
        body = data[offset + 12:end - 4]
        (body_crc,) = struct.unpack("<I", data[end - 4:end])
        if header_crc != _masked(crc32c(header)) or body_crc != _masked(crc32c(body)):
            yield offset, None
            return
        yield offset, body
        offset = end


def trim_events(directory: str | Path, last_step: int) -> None:
    """Rewrite each event file under ``directory`` without the scalars after ``last_step`` (and
    without a record a kill cut short), so a resumed run logs those steps once, not twice."""
    for path in sorted(Path(directory).glob("*/events.out.tfevents.*")):
        data = path.read_bytes()
        kept, changed = [], False
        for _, body in _records(data):
            if body is None or _step(body) > last_step:
                changed = True
                continue
            kept.append(_record(body))
        if changed:
            tmp = path.with_name(path.name + ".tmp")
            tmp.write_bytes(b"".join(kept))
            tmp.replace(path)


def _step(event: bytes) -> int:
    """The event's step; 0 (kept by any trim) for an event this module cannot decode."""
    try:
        step = next((value for number, value in _fields(event) if number == 2), 0)
    except IndexError:
        return 0
    return step if isinstance(step, int) else 0


def _read_varint(data: bytes, i: int) -> tuple[int, int]:
    value = shift = 0
    while True:
        byte = data[i]
        value |= (byte & 0x7F) << shift
        i += 1
        shift += 7
        if not byte & 0x80:
            return value, i


def _fields(data: bytes):
    i = 0
    while i < len(data):
        key, i = _read_varint(data, i)
        number, wire = key >> 3, key & 7
        if wire == 0:
            value, i = _read_varint(data, i)
        elif wire == 1:
            value, i = data[i:i + 8], i + 8
        elif wire == 5:
            value, i = data[i:i + 4], i + 4
        else:
            length, i = _read_varint(data, i)
            value, i = data[i:i + length], i + length
        yield number, value


def _decode_scalars(event: bytes) -> list[tuple[int, str, float]]:
    step, summary = 0, None
    for number, value in _fields(event):
        if number == 2:
            step = value
        elif number == 5:
            summary = value
    if summary is None:
        return []
    out = []
    for _, value in _fields(summary):
        tag, simple = "", 0.0
        for number, part in _fields(value):
            if number == 1:
                tag = part.decode()
            elif number == 2:
                (simple,) = struct.unpack("<f", part)
        out.append((step, tag, simple))
    return out
