"""Names that become parts of file paths: scenario, variant and sweep names.

A name is 1 to 64 characters of letters, digits, ``_``, ``-`` and ``.``, and does not start with a dot
(so it is never ``.``, ``..``, a hidden file, an absolute path or a path with a separator in it). Every
name that an output path is built from passes :func:`check_name` first.
"""

from __future__ import annotations

import re

from .errors import UserError

__all__ = ["NAME_PATTERN", "NAME_MAX", "NAME_RULE", "name_problem", "check_name", "shown"]

NAME_MAX = 64
NAME_PATTERN = rf"[A-Za-z0-9_-][A-Za-z0-9_.-]{{0,{NAME_MAX - 1}}}"
_NAME = re.compile(NAME_PATTERN)
NAME_RULE = (f"1 to {NAME_MAX} letters, digits, '_', '-' or '.', not starting with a dot")


def shown(text: str, limit: int = 40) -> str:
    """``text`` quoted, cut to about ``limit`` characters (an error line stays one short line)."""
    return repr(text if len(text) <= limit else text[:limit - 3] + "...")


def name_problem(name: object) -> str:
    """Why ``name`` is not a name (empty string when it is one); the reason names no value."""
    if not isinstance(name, str):
        return f"must be a string, got {type(name).__name__}"
    if _NAME.fullmatch(name):
        return ""
    return f"must be {NAME_RULE} (it names a folder)"


def check_name(name: object, field: str) -> str:
    """``name`` if it is a name, else a one-line :class:`UserError` naming ``field`` and the value."""
    problem = name_problem(name)
    if problem:
        raise UserError(f"{field}: {problem}, got {shown(str(name))}")
    return name  # type: ignore[return-value]
