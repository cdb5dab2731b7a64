"""Reading an input file the user names, bounded: a regular file of at most a stated size, or a one-line error.

A scenario, sweep, compare.json or manifest is read whole; a name that points at ``/dev/zero``, a FIFO, a
folder or a multi-gigabyte file would otherwise hang the command or fill the memory. The error names the file
and what is wrong with it, never its content.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from .errors import UserError

__all__ = ["MAX_INPUT_BYTES", "read_text", "not_a_file"]

#: the largest input file read (16 MiB): the largest shipped scenario is about 10 KB, a sweep store's
#: manifest a few hundred KB
MAX_INPUT_BYTES = 16 * 2**20

_KINDS = ((stat.S_ISDIR, "a folder"), (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
          (stat.S_ISFIFO, "a pipe"), (stat.S_ISSOCK, "a socket"))


def not_a_file(mode: int) -> str:
    """What a non-regular file is ("" for a regular file)."""
    return "" if stat.S_ISREG(mode) else next((what for test, what in _KINDS if test(mode)), "not a regular file")


def read_text(path: str | Path, what: str, limit: int = MAX_INPUT_BYTES) -> str:
    """The UTF-8 text of ``path``, a ``what`` ("scenario file", "sweep file"…): a regular file of at most
    ``limit`` bytes (checked before and while reading: /proc files say size 0). FileNotFoundError and
    UnicodeDecodeError propagate (each caller words them); anything else wrong is a one-line UserError naming
    the file."""
    path = Path(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise
    except OSError as exc:
        raise UserError(f"{path}: cannot read the {what}: {exc.strerror or exc}") from None
    kind = not_a_file(st.st_mode)
    if kind:
        raise UserError(f"{path}: {kind}, not a {what}")
    if st.st_size > limit:
        raise UserError(f"{path}: {st.st_size:,} bytes, more than a {what} may hold ({limit:,})")
    try:
        with open(path, "rb") as f:
            data = f.read(limit + 1)
    except OSError as exc:
        raise UserError(f"{path}: cannot read the {what}: {exc.strerror or exc}") from None
    if len(data) > limit:
        raise UserError(f"{path}: more than {limit:,} bytes, more than a {what} may hold")
    return data.decode("utf-8")
