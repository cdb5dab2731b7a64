"""Numba's on-disk kernel cache, kept consistent across the package's files.

numba keys a cached kernel on its own source file's time stamp and size only. The tick
kernel in ``sim/tick.py`` and the engine's cfunc in ``engine.py`` inline kernels from other
files (the law, the baselines, the observer, the encoder), so after one of those changes
(an edit, a merge, an upgrade that leaves ``tick.py`` as it was) numba would load the old
compiled tick and run the old law without a word. At import, :func:`ensure_fresh`
compares a digest of every kernel source file with the one stored beside the cache and,
when it differs, deletes the package's cached kernels, so numba compiles them afresh (once,
a few seconds).
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

__all__ = ["kernel_modules", "ensure_fresh", "is_cold"]

STAMP = "kernels.sha256"
_MARK = "cache=True"


def kernel_modules(pkg: Path) -> list[Path]:
    """Every module of ``pkg`` (relative path, sorted) with a ``cache=True`` numba kernel: derived
    from the sources, so a new kernel module is guarded without editing a list; any of them may be
    inlined into the tick."""
    me = Path(__file__).resolve()
    return sorted(f.relative_to(pkg) for f in pkg.rglob("*.py")
                  if "__pycache__" not in f.parts and f.resolve() != me and _MARK in f.read_text(encoding="utf-8"))


def _digest(pkg: Path, modules: list[Path]) -> str:
    h = hashlib.sha256()
    for rel in modules:
        h.update(rel.as_posix().encode())
        h.update((pkg / rel).read_bytes())
    return h.hexdigest()


def _cache_dirs(pkg: Path, rel: Path) -> list[Path]:
    """Where numba keeps the kernels of module ``rel``: ``__pycache__`` beside its source, or under
    ``NUMBA_CACHE_DIR`` when that is set (the sources' path mirrored below it)."""
    dirs = [(pkg / rel).parent / "__pycache__"]
    root = os.environ.get("NUMBA_CACHE_DIR")
    if root:
        dirs += [d / rel.parent for d in Path(root).rglob(pkg.name) if d.is_dir()]
    return dirs


def ensure_fresh(pkg: Path | None = None) -> bool:
    """Delete the cached kernels of ``pkg`` (default: this package) when any kernel source
    changed since they were stored; return True when it deleted them. Best effort: a folder
    that cannot be written is left alone (numba then cannot cache there either)."""
    pkg = Path(__file__).resolve().parent if pkg is None else pkg
    modules = kernel_modules(pkg)
    digest = _digest(pkg, modules)
    stamp = pkg / "__pycache__" / STAMP
    try:
        if stamp.read_text().strip() == digest:
            return False
    except OSError:
        pass
    try:
        for rel in modules:
            for d in _cache_dirs(pkg, rel):
                for f in [*d.glob(f"{rel.stem}.*.nbi"), *d.glob(f"{rel.stem}.*.nbc")]:
                    f.unlink(missing_ok=True)
        stamp.parent.mkdir(exist_ok=True)
        tmp = stamp.with_name(f".{STAMP}.{os.getpid()}")
        tmp.write_text(digest + "\n")
        os.replace(tmp, stamp)
    except OSError:
        return False
    return True


def is_cold(module: str | Path, name: str) -> bool:
    """Whether numba has no cached kernel ``name`` of ``module`` (a source file's path) yet: its first use
    compiles it (seconds to tens of seconds), which a command says before the silence."""
    module = Path(module).resolve()
    pkg = Path(__file__).resolve().parent
    try:
        rel = module.relative_to(pkg)
    except ValueError:
        return False
    return not any(any(d.glob(f"{rel.stem}.{name}-*.nbi")) for d in _cache_dirs(pkg, rel))
