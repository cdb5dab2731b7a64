"""What every ``pantilt-mj`` command shares: exit codes, typed flags (bad values: one line, exit 2), loading a
scenario by file or shipped name. Command modules (``app``, ``tune``) import it; it imports none of them."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from pathlib import Path

__all__ = ["EXIT_CHECK", "EXIT_USAGE", "EXIT_DIVERGED", "EXIT_INTERNAL", "EXIT_INTERRUPTED", "SEED", "POSITIVE_INT",
           "SECONDS", "NON_NEGATIVE"]

EXIT_CHECK, EXIT_USAGE, EXIT_DIVERGED, EXIT_INTERNAL, EXIT_INTERRUPTED = 1, 2, 3, 4, 130


def _flag_type(check: Callable[[str], object], what: str) -> Callable[[str], object]:
    """An argparse ``type``: ``check(text)`` or a one-line error saying what was expected."""
    def parse(text: str) -> object:
        try:
            return check(text)
        except (ValueError, OverflowError):
            raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}") from None
    parse.__name__ = what
    return parse


def _int_at_least(lo: int) -> Callable[[str], int]:
    def check(text: str) -> int:
        v = int(text)
        if v < lo:
            raise ValueError
        return v
    return check


def _float_where(ok: Callable[[float], bool]) -> Callable[[str], float]:
    def check(text: str) -> float:
        v = float(text)
        if not (math.isfinite(v) and ok(v)):
            raise ValueError
        return v
    return check


SEED = _flag_type(_int_at_least(0), "a non-negative integer")
POSITIVE_INT = _flag_type(_int_at_least(1), "a positive integer")
SECONDS = _flag_type(_float_where(lambda v: v > 0), "a positive number of seconds")
NON_NEGATIVE = _flag_type(_float_where(lambda v: v >= 0), "a non-negative number")


def _scenario_path(arg: str) -> Path:
    from ..library import resolve_scenario

    return resolve_scenario(arg)


def _load(arg: str):  # noqa: ANN202 - a Scenario
    from ..scenario.schema import load_scenario

    return load_scenario(_scenario_path(arg))
