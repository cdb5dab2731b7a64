"""The one exception type for users' mistakes.

The CLI turns a ``UserError`` into one line on stderr and exit code 2; any
other exception is a bug and may show a traceback.
"""

from __future__ import annotations

import errno


class UserError(Exception):
    """Bad input from a user: a scenario file, a CLI flag or a model file."""


class ModelError(UserError):
    """A model file that is missing or malformed, or an override that does not fit it."""


class ScenarioError(UserError):
    """A scenario file that does not validate. ``problems``: every problem found (one line each, the first is the
    message); ``pantilt-mj validate`` prints them all, the other commands the first with a count of the rest."""

    def __init__(self, message: str, problems: list[str] | None = None) -> None:
        self.problems = problems or [message]
        more = len(self.problems) - 1
        super().__init__(message + (f" (and {more} more problem{'s' * (more > 1)}: pantilt-mj validate lists them)"
                                    if more else ""))


class DiskFull(UserError):
    """A write that failed for want of room: a full disk, a quota, a file size limit (``ulimit -f``)."""


#: errno values that mean "no room", and how a one-line error says each
NO_ROOM = {errno.EFBIG: "file too large (file size limit)", errno.ENOSPC: "no space left on device",
           errno.EDQUOT: "disk quota exceeded"}


def no_room(exc: BaseException) -> str:
    """The reason when ``exc`` is a write that failed for want of room (EFBIG, ENOSPC, EDQUOT), else ``""``."""
    if isinstance(exc, DiskFull):
        return str(exc)
    return NO_ROOM.get(getattr(exc, "errno", None) or 0, "") if isinstance(exc, OSError) else ""
