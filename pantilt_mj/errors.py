"""The one exception type for users' mistakes.

The CLI turns a ``UserError`` into one line on stderr and exit code 2; any
other exception is a bug and may show a traceback.
"""

from __future__ import annotations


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
