"""Stored results: ``results/NAME.json`` in the checkout, one per experiment, committed.

A file holds the experiment's name, the digest of its definition (``definition_sha256``), each input file's
digest (``inputs``: path under the checkout → sha256; the MJCF model is an input of every experiment), the
commit it ran on (``commit``, ``+dirty`` when the tree had uncommitted changes), when (``created``, UTC),
the wall time (``wall_s``) and ``rows``: one per job, ``{"id", "kind", "args", "out", "cost_s"}``, one row a
line so that a regeneration's diff reads row by row. Floats are written as Python's ``repr`` (JSON numbers
that read back to the same double), so a stored out compares to a rerun's to the bit.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import time
from pathlib import Path

from ..library import model_file
from .base import Experiment, ExperimentError, Results, Row, digest, ids

__all__ = ["versions", "checkout_root", "results_dir", "load", "load_all", "save", "stale_reasons", "input_digests",
           "commit_of"]


def checkout_root() -> Path:
    """The source checkout holding this package (README.md, docs/ and results/ beside it)."""
    root = Path(__file__).resolve().parents[2]
    if not (root / "docs").is_dir() or not (root / "README.md").is_file():
        raise ExperimentError(f"{root}: not a source checkout (no docs/ and README.md): the experiments, their "
                              "stored results and the docs they render live in the repository, not in a wheel")
    return root


def results_dir(root: Path | None = None) -> Path:
    return (root or checkout_root()) / "results"


def _rel(path: Path, root: Path) -> str:
    """``path`` as the results name it: relative to the checkout when it is inside (scenarios/, sweeps/, models/)."""
    p = Path(path).resolve()
    try:
        return p.relative_to(root.resolve()).as_posix()
    except ValueError:
        return p.as_posix()


def input_digests(exp: Experiment, root: Path) -> dict[str, str]:
    """Each file ``exp`` reads (its inputs and the model) → sha256 of its bytes."""
    files = [*exp.inputs(), model_file()]
    return {_rel(f, root): hashlib.sha256(Path(f).read_bytes()).hexdigest() for f in dict.fromkeys(files)}


def commit_of(root: Path) -> str:
    """HEAD's commit (``+dirty`` if tracked files differ from it), or "unknown" outside git."""
    try:
        head = subprocess.run(["git", "rev-parse", "--short=12", "HEAD"], cwd=root, capture_output=True,
                              text=True, timeout=10)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                               capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    if head.returncode != 0:
        return "unknown"
    return head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")


def versions() -> dict[str, str]:
    """The releases a row's bits depend on (a bit-exact rerun needs the same ones: pyproject pins them)."""
    import platform
    from importlib.metadata import version

    return {"python": platform.python_version(), "machine": platform.machine(),
            **{p: version(p) for p in ("mujoco", "numba", "numpy", "scipy")}}


def path_of(name: str, root: Path | None = None) -> Path:
    return results_dir(root) / f"{name}.json"


def load(name: str, root: Path | None = None) -> dict | None:
    """The stored result of ``name``, or None when there is none."""
    p = path_of(name, root)
    if not p.is_file():
        return None
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ExperimentError(f"{p}: not a readable result file: {exc}") from None


def load_all(names: list[str], root: Path | None = None) -> Results:
    return Results({n: d for n in names if (d := load(n, root)) is not None})


def save(exp: Experiment, rows: list[Row], wall_s: float, root: Path) -> Path:
    """Write ``results/NAME.json`` (beside it first, then renamed into place: never a half-written file)."""
    ids(rows)  # every row found by its id
    head = {"experiment": exp.name, "what": exp.what, "definition_sha256": digest(exp.definition()),
            "inputs": input_digests(exp, root), "commit": commit_of(root),
            "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "wall_s": round(wall_s, 1),
            "cpus": os.cpu_count(), "load_avg": round(os.getloadavg()[0], 2), "versions": versions()}
    lines = ["{" + json.dumps(head, indent=1)[1:-2] + ',\n "rows": [']
    lines += [" " + json.dumps(r, sort_keys=True, allow_nan=True) + ("," if i < len(rows) - 1 else "")
              for i, r in enumerate(rows)]
    lines.append("]}\n")
    dst = path_of(exp.name, root)
    dst.parent.mkdir(parents=True, exist_ok=True)
    tmp = dst.with_name(f".{dst.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text("\n".join(lines), encoding="utf-8")
        os.replace(tmp, dst)
    finally:
        tmp.unlink(missing_ok=True)
    return dst


def stale_reasons(exp: Experiment, stored: dict | None, root: Path) -> list[str]:
    """Why the stored result of ``exp`` no longer stands for it (empty: it is current)."""
    if stored is None:
        return ["no stored result"]
    out = []
    if stored.get("definition_sha256") != digest(exp.definition()):
        out.append("its definition changed")
    now = input_digests(exp, root)
    was = stored.get("inputs", {})
    changed = sorted(k for k in now.keys() | was.keys() if now.get(k) != was.get(k))
    if changed:
        out.append("inputs changed: " + ", ".join(changed[:4]) + (" …" if len(changed) > 4 else ""))
    return out
