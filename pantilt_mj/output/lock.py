"""Advisory locks on what a command writes: a run folder (``OUT/<scenario>/``) or a sweep store.

A lock is a file ``FOLDER/.pantilt.lock``, created exclusively (``O_CREAT | O_EXCL | O_NOFOLLOW``) and
holding its holder as JSON: pid, host, start time (UTC) and command. A second writer finds it and
stops with one line naming the holder (:class:`UserError`, exit 2). A lock whose holder is gone (its
pid no longer runs on this host: a ``kill -9``, a power cut) is taken over, with a note on stderr. A
lock from another host is never taken over: only its holder, or a person, removes it.

The folders a lock had to create are removed again when it is released, if they are empty, so a
refused command leaves no folder behind.
"""

from __future__ import annotations

import json
import os
import socket
import stat
import sys
import time
from pathlib import Path
from types import TracebackType

from ..errors import DiskFull, UserError, no_room
from .files import alive, create_exclusive

__all__ = ["LOCK_NAME", "Lock", "holder_of"]

LOCK_NAME = ".pantilt.lock"
_UNWRITTEN_S = 10.0  # a lock file still empty after this long lost its writer between create and write


def holder_of(path: Path) -> dict | None:
    """The holder a lock file names (pid, host, started, command), or None when it is unreadable (a link
    planted at its name is not followed, nor a FIFO waited on: neither is a lock)."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError:
        return None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            return None
        with os.fdopen(os.dup(fd), "rb") as f:
            data = json.loads(f.read(65536).decode("utf-8"))
    except (OSError, ValueError):
        return None
    finally:
        os.close(fd)
    if not isinstance(data, dict) or not isinstance(data.get("pid"), int):
        return None
    return data


def _describe(h: dict) -> str:
    return f"pid {h['pid']} on {h.get('host', '?')} since {h.get('started', '?')} ({h.get('command', '?')})"


class Lock:
    """The lock of ``folder`` for ``what`` (e.g. "run folder", "sweep store"), held while in a ``with``."""

    def __init__(self, folder: Path, what: str) -> None:
        self.folder, self.what = Path(folder), what
        self.path = self.folder / LOCK_NAME
        self._created: list[Path] = []
        self._held = False

    def acquire(self) -> Lock:
        self._mkdirs()
        me = {"pid": os.getpid(), "host": socket.gethostname(),
              "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
              "command": " ".join(["pantilt-mj", *sys.argv[1:]])[:200]}
        for _ in range(3):
            try:
                fd = create_exclusive(self.path, 0o644)
            except UserError:
                self._take_over_if_stale()
                continue
            try:
                with os.fdopen(fd, "w", encoding="utf-8") as f:
                    json.dump(me, f)
            except OSError as exc:  # a full disk: no lock, and no empty lock file to mislead the next writer
                self.path.unlink(missing_ok=True)
                self._cleanup()
                room = no_room(exc)
                raise (DiskFull if room else UserError)(f"{self.folder}: cannot write the {self.what}'s lock "
                                                        f"{self.path}: {room or exc.strerror or exc}") from None
            self._held = True
            return self
        self._cleanup()
        raise UserError(f"{self.folder}: cannot take the {self.what}'s lock {self.path}")

    def _take_over_if_stale(self) -> None:
        h = holder_of(self.path)
        if h is None:
            try:
                age = time.time() - os.lstat(self.path).st_mtime
            except FileNotFoundError:
                return  # released meanwhile: try again
            if age < _UNWRITTEN_S:
                self._refuse(f"a lock being written ({self.path})")
            stale = "an unreadable lock"
        elif h.get("host") == socket.gethostname() and not alive(h["pid"]):
            stale = f"a stale lock of {_describe(h)}, which is gone"
        else:
            self._refuse(f"in use by {_describe(h)}")
        print(f"note: {self.folder}: took over {stale}", file=sys.stderr)
        try:
            self.path.unlink()
        except FileNotFoundError:
            pass

    def _refuse(self, why: str) -> None:
        self._cleanup()
        raise UserError(f"{self.folder}: the {self.what} is {why}; wait for it to finish, or remove "
                        f"{self.path} if that process is gone")

    def release(self) -> None:
        if self._held:
            h = holder_of(self.path)
            if h is not None and h["pid"] == os.getpid():
                self.path.unlink(missing_ok=True)
            self._held = False
        self._cleanup()

    def _mkdirs(self) -> None:
        missing = []
        d = self.folder
        try:
            while not d.exists():
                missing.append(d)
                d = d.parent
            if not d.is_dir():
                raise UserError(f"{self.folder}: cannot write: {d} is a file, not a folder")
            for d in reversed(missing):
                d.mkdir()
                self._created.append(d)
        except FileExistsError:
            pass
        except OSError as exc:
            self._cleanup()
            raise UserError(f"{d}: cannot create the folder: {exc.strerror}") from None

    def _cleanup(self) -> None:
        for d in reversed(self._created):
            try:
                d.rmdir()  # only if empty
            except OSError:
                pass
        self._created.clear()

    def __enter__(self) -> Lock:
        return self.acquire()

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.release()
