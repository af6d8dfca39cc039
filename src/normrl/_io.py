"""Writing results so that nothing is left half-written (a temporary file beside the target,
then an atomic rename), an output directory checked before a run writes into it, and a lock
file so that two runs never write into one directory at once."""

from __future__ import annotations

import errno
import json
import os
import socket
import time
from pathlib import Path
from typing import Any

from normrl.errors import NormrlError

LOCK = ".lock"


def write_text_atomic(path: str | Path, text: str) -> None:
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def write_json_atomic(path: str | Path, data: Any) -> None:
    write_text_atomic(path, json.dumps(data, indent=2) + "\n")


def prepare_out(out: Path, flag: str = "--out") -> None:
    """Create the output directory, or say in one line why it cannot be one."""
    for parent in (out, *out.parents):
        if parent.exists() and not parent.is_dir():
            where = "is" if parent == out else f"is under {parent}, which is"
            raise NormrlError(f"{flag} {out} {where} a file, not a directory")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise NormrlError(f"{flag} {out}: cannot create the directory: "
                          f"{exc.strerror or exc}") from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise NormrlError(f"{flag} {out}: the directory is not writable")


class DirectoryLock:
    """``directory/.lock`` holding this process's PID while it writes there.

    A second process is refused with the holder's PID; a lock whose process is gone (a run
    killed with SIGKILL leaves its lock behind) is taken over. A lock written on another host
    cannot be checked and is taken to be held.
    """

    def __init__(self, directory: Path, what: str = "run"):
        self.path = Path(directory) / LOCK
        self.what = what
        self.held = False

    def __enter__(self) -> DirectoryLock:
        self.acquire()
        return self

    def __exit__(self, *exc_info) -> None:
        self.release()

    def acquire(self) -> None:
        for _ in range(2):  # the second try follows removing a stale lock
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                if not self._remove_if_stale():
                    break
                continue
            except OSError as exc:
                raise NormrlError(f"{self.path.parent}: cannot write there: "
                                  f"{exc.strerror or exc}") from None
            with os.fdopen(fd, "w") as handle:
                json.dump({"pid": os.getpid(), "host": socket.gethostname()}, handle)
            self.held = True
            return
        holder = self._holder()
        pid = holder.get("pid", "?")
        host = holder.get("host")
        elsewhere = f" on {host}" if host and host != socket.gethostname() else ""
        raise NormrlError(f"{self.path.parent} is in use by another {self.what} (PID {pid}"
                          f"{elsewhere}); wait for it to end or choose another --out "
                          f"(remove {self.path} only if that process is gone)")

    def release(self) -> None:
        if self.held:
            self.held = False
            try:
                self.path.unlink()
            except FileNotFoundError:
                pass

    def _holder(self) -> dict[str, Any]:
        try:
            holder = json.loads(self.path.read_text())
        except (OSError, ValueError):
            return {}
        return holder if isinstance(holder, dict) else {}

    def _remove_if_stale(self) -> bool:
        """Remove the lock when its process is gone; True if it was removed (or vanished)."""
        holder = self._holder()
        pid, host = holder.get("pid"), holder.get("host")
        if host not in (None, socket.gethostname()):
            return False
        if type(pid) is int and pid > 0 and _alive(pid):
            return False
        if not holder and self.path.exists() and _young(self.path):
            return False  # being written by a process that has just created it
        try:
            self.path.unlink()
        except FileNotFoundError:
            pass
        return True


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except OSError as exc:
        return exc.errno == errno.EPERM  # exists, owned by another user
    return True


def _young(path: Path, seconds: float = 5.0) -> bool:
    try:
        return time.time() - path.stat().st_mtime < seconds
    except OSError:
        return False
