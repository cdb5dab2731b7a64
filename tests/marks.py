"""Marks shared by the test modules (tests/ is on sys.path)."""

import pytest


def slow_but_the_first(cases: list) -> list:
    """Parametrize cases of which only the first runs in the fast subset (``pytest -m "not slow"``): the
    others, each a subprocess or a run of seconds, are marked slow."""
    return [c if i == 0 else pytest.param(*(c if isinstance(c, tuple) else (c,)), marks=pytest.mark.slow)
            for i, c in enumerate(cases)]
