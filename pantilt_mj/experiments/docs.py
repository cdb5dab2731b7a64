"""Generated blocks in README.md, docs/*.md and models/README.md, rendered from stored results.

A block stands between two markers::

    <!-- build:NAME -->
    ... generated text: never edit by hand ...
    <!-- /build:NAME -->

and exactly one experiment of the catalog declares NAME among its ``markers``. :func:`render_all` writes
every block (and each experiment's pictures) from ``results/``; with ``check`` it compares instead and
returns the differences. A marker no experiment declares, or a declared marker missing from the docs, is an
error: a quoted figure always has an experiment behind it.
"""

from __future__ import annotations

import difflib
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

from .base import Experiment, ExperimentError, Results

__all__ = ["DOC_FILES", "MARK", "doc_files", "markers", "render_all", "Rendered", "tidy"]

DOC_FILES = ("README.md", "docs/*.md", "models/README.md")
MARK = re.compile(r"<!-- build:(?P<name>[\w.-]+) -->\n(?P<body>.*?)<!-- /build:(?P=name) -->", re.S)


def doc_files(root: Path) -> list[Path]:
    return sorted({p for pat in DOC_FILES for p in root.glob(pat) if p.is_file()})


def markers(root: Path) -> dict[str, list[Path]]:
    """Every marked block name and the files it stands in."""
    found: dict[str, list[Path]] = {}
    for f in doc_files(root):
        for m in MARK.finditer(f.read_text(encoding="utf-8")):
            found.setdefault(m.group("name"), []).append(f)
    return found


def tidy(text: str) -> str:
    """A block's text as it stands in a file: no trailing spaces, one final newline."""
    return "\n".join(ln.rstrip() for ln in text.rstrip("\n").splitlines()) + "\n"


def check_markers(catalog: dict[str, Experiment], root: Path) -> None:
    """Raise unless the docs' markers and the catalog's declared markers are the same set."""
    found = markers(root)
    declared: dict[str, str] = {}
    for exp in catalog.values():
        for m in exp.markers:
            if m in declared:
                raise ExperimentError(f"marker {m!r} declared by both {declared[m]} and {exp.name}")
            declared[m] = exp.name
    orphans = sorted(set(found) - set(declared))
    missing = sorted(set(declared) - set(found))
    if orphans:
        n = orphans[0]
        raise ExperimentError(f"block {n!r} in {', '.join(str(p.relative_to(root)) for p in found[n])} has no "
                              "experiment (pantilt-mj experiments list)")
    if missing:
        raise ExperimentError(f"experiment {declared[missing[0]]} declares marker {missing[0]!r}, which no doc holds")


@dataclass
class Rendered:
    """What a render did or, with ``check``, found: the files whose blocks differ (their diffs) and the
    pictures written."""

    diffs: dict[str, str] = field(default_factory=dict)
    written: list[str] = field(default_factory=list)


def render_all(catalog: dict[str, Experiment], results: Results, root: Path, check: bool,
               only: list[str] | None = None) -> Rendered:
    """Render every experiment's blocks (``only`` those experiments: then a marker of another experiment, or
    of none, is left alone) into the docs under ``root``."""
    if only is None:
        check_markers(catalog, root)
    else:
        found = markers(root)
        lost = [m for n in only for m in catalog[n].markers if m not in found]
        if lost:
            raise ExperimentError(f"marker {lost[0]!r} is in no doc")
    texts: dict[str, str] = {}
    pictures: dict[str, bytes] = {}
    for name, exp in catalog.items():
        if only is not None and name not in only:
            continue
        got = exp.render(results)
        if set(got) != set(exp.markers):
            raise ExperimentError(f"{name}: render gave blocks {sorted(got)}, declared {sorted(exp.markers)}")
        texts.update({k: tidy(v) for k, v in got.items()})
        if exp.figures is not None and not check:
            pictures.update(exp.figures(results))
    out = Rendered()
    for rel, data in pictures.items():
        dst = root / rel
        if dst.is_file() and dst.read_bytes() == data:
            continue
        _replace(dst, data)
        out.written.append(rel)
    for f in doc_files(root):
        old = f.read_text(encoding="utf-8")
        new = MARK.sub(lambda m: f"<!-- build:{m['name']} -->\n{texts.get(m['name'], m['body'])}"
                                 f"<!-- /build:{m['name']} -->", old)
        if new == old:
            continue
        rel = str(f.relative_to(root))
        if check:
            diff = difflib.unified_diff(old.splitlines(), new.splitlines(), f"{rel} (as committed)",
                                        f"{rel} (as the stored results render it)", lineterm="", n=1)
            out.diffs[rel] = "\n".join(list(diff)[:80])
        else:
            _replace(f, new.encode("utf-8"))
            out.written.append(rel)
    return out


def _replace(dst: Path, data: bytes) -> None:
    tmp = dst.with_name(f".{dst.name}.render-{os.getpid()}.tmp")
    try:
        tmp.write_bytes(data)
        os.replace(tmp, dst)
    finally:
        tmp.unlink(missing_ok=True)
