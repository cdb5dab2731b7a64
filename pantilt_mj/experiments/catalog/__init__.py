"""The experiments the docs quote, one module per topic; each module's ``EXPERIMENTS`` lists its own.

Adding one: a module here (or an entry in one) with an :class:`~pantilt_mj.experiments.base.Experiment`,
its markers in the docs, then ``pantilt-mj experiments run NAME`` and ``render`` (docs/experiments.md).
"""

from __future__ import annotations

import importlib
import pkgutil

from ..base import Experiment

__all__ = ["catalog"]

_CATALOG: dict[str, Experiment] = {}


def catalog() -> dict[str, Experiment]:
    """Every experiment by name, in module order (each module's in its own order)."""
    if not _CATALOG:
        for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
            mod = importlib.import_module(f"{__name__}.{info.name}")
            for exp in getattr(mod, "EXPERIMENTS", ()):
                if exp.name in _CATALOG:
                    raise ValueError(f"experiment {exp.name!r} defined twice")
                _CATALOG[exp.name] = exp
    return _CATALOG
