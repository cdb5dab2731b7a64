"""What a recording says about its run, as Rerun properties: the package's git commit, and nested
metadata flattened to the values Rerun stores (``a.b.c`` keys; str, numbers, float arrays, string lists).
"""

from __future__ import annotations

import subprocess
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr


def git_commit() -> str | None:
    """``git rev-parse HEAD`` of the repository holding this package (+ ``-dirty``), or None."""
    repo = Path(__file__).resolve().parents[3]
    try:
        head = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=repo, capture_output=True, text=True, timeout=5, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"], cwd=repo, capture_output=True, text=True,
            timeout=5,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return f"{head}-dirty" if dirty else head or None


def flatten(d: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested dict -> ``{'a.b.c': value}`` with values Rerun can store (str, numbers, arrays)."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}.{k}" if prefix else str(k)
        if isinstance(v, Mapping):
            out.update(flatten(v, key))
        elif v is None:
            continue
        elif isinstance(v, (str, bool, int, float, np.number, np.bool_)):
            out[key] = v.item() if isinstance(v, (np.number, np.bool_)) else v
        elif isinstance(v, Path):
            out[key] = str(v)
        else:
            arr = np.asarray(v)
            if arr.dtype.kind in "biuf":
                out[key] = arr.astype(float).ravel()
            else:
                out[key] = [str(x) for x in np.atleast_1d(arr).ravel()]
    return out


def any_values(values: Mapping[str, Any]) -> rr.AnyValues:
    return rr.AnyValues(**{k: (v if isinstance(v, (list, np.ndarray)) else [v]) for k, v in values.items()})
