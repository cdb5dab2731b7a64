"""The sweep store: one Parquet dataset of result rows under ``DIR/rows/``, plus a manifest.

Layout of ``DIR/``::

    manifest.json   sweep and base-scenario hashes, package version, git commit and source hash, the
                    hashes of users' controller modules, schema, progress
    points.json     the expanded points (point id, seed, axis values, drawn plant values, and the dotted
                    scenario keys each sets), written first
    rows/part-*.parquet   result rows, one small file per batch, each written to a hidden temporary
                    file and renamed into place, so a reader never sees half a file
    rrd/            recordings of the points the sweep file asks for

A row per (point, variant, seed), with an explicit fixed schema
(:func:`row_schema`): the swept values, the drawn plant values, the metrics'
scalars per axis, status, reason and wall times. ``--resume`` runs the set
difference between the expanded tasks and the stored rows. ``--force`` never
deletes the old store before the new one is complete: the new sweep runs in
``DIR.partial/`` and replaces ``DIR`` only once every row is written.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import time
import uuid
from dataclasses import dataclass
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from .. import __version__
from ..errors import DiskFull, UserError, no_room
from ..plant.model import JOINTS
from ..reading import read_text
from ..output.files import create_exclusive, link_problem
from ..output.lock import LOCK_NAME
from ..output.report import write_json
from .spec import METRICS, Sweep, perturbation_columns

__all__ = ["METRICS", "row_schema", "Store", "open_store", "read_rows", "scan_rows", "Scan", "read_manifest",
           "git_commit", "package_sha256", "changed_module"]

_TYPES = {"float64": pa.float64(), "int64": pa.int64(), "bool": pa.bool_(), "string": pa.string()}
ROWS, MANIFEST, POINTS = "rows", "manifest.json", "points.json"
# Rows reach disk every FLUSH_ROWS rows or FLUSH_SECONDS s (env PANTILT_MJ_SWEEP_FLUSH_S overrides the latter;
# 0 writes every row as it comes, as the tests do).
FLUSH_ROWS, FLUSH_SECONDS = 64, 5.0


def row_schema(axis_columns: dict[str, str]) -> pa.Schema:
    """The fixed row schema of a sweep with these axis columns (name → type name)."""
    fields = [pa.field("point", pa.int64(), nullable=False), pa.field("seed", pa.int64(), nullable=False),
              pa.field("variant", pa.string(), nullable=False)]
    fields += [pa.field(c, _TYPES[t]) for c, t in axis_columns.items()]
    fields += [pa.field(c, pa.float64()) for c in perturbation_columns()]
    fields += [pa.field("status", pa.string(), nullable=False), pa.field("reason", pa.string()),
               pa.field("t_end", pa.float64())]
    fields += [pa.field(f"{ax}_{m}", pa.float64()) for ax in JOINTS for m in METRICS]
    fields += [pa.field("wall_s", pa.float64()), pa.field("point_wall_s", pa.float64())]
    return pa.schema(fields)


def git_commit() -> str:
    """The package checkout's commit, or "unknown" outside a git checkout."""
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=Path(__file__).resolve().parent,
                             capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return out.stdout.strip() if out.returncode == 0 and out.stdout.strip() else "unknown"


def package_sha256() -> str:
    """sha256 over the package's own Python sources (relative path and bytes of each, sorted): which code ran,
    also where no git commit is known (an installed package)."""
    pkg = Path(__file__).resolve().parent.parent
    h = hashlib.sha256()
    for f in sorted(p for p in pkg.rglob("*.py") if "__pycache__" not in p.parts):
        h.update(f.relative_to(pkg).as_posix().encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def read_manifest(root: Path) -> dict:
    """``DIR/manifest.json``; a one-line UserError when DIR is not a sweep store."""
    path = root / MANIFEST
    try:
        return json.loads(read_text(path, "sweep store's manifest"))
    except FileNotFoundError:
        raise UserError(f"{root}: not a sweep store (no {MANIFEST})") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise UserError(f"{path}: unreadable manifest: {exc}") from None


def _schema_of(manifest: dict) -> pa.Schema:
    return row_schema(manifest["axis_columns"])


@dataclass
class Scan:
    """What ``DIR/rows/`` holds: the rows of its readable part files (one per (point, variant, seed), sorted),
    the files that could not be read (stray files, truncated or foreign parts) and the duplicate rows dropped."""

    table: pa.Table
    unreadable: list[Path]
    duplicates: int
    parts: list[Path]

    def damage(self) -> str:
        """One line on what is wrong, or ``""``."""
        out = []
        if self.unreadable:
            names = ", ".join(p.name[:60] for p in self.unreadable[:3]) + (" ..." if len(self.unreadable) > 3 else "")
            out.append(f"{len(self.unreadable)} unreadable file{'s' * (len(self.unreadable) != 1)} in rows/ "
                       f"skipped ({names})")
        if self.duplicates:
            out.append(f"{self.duplicates} duplicate row{'s' * (self.duplicates != 1)} dropped")
        return "; ".join(out)


def scan_rows(root: Path, manifest: dict | None = None) -> Scan:
    """The rows of the store at ``root``, each part file read on its own: a file that is not a readable part
    of this store's schema is skipped and named (hidden temporary files are ignored); a row stored twice is
    kept once (the first by file name). Sorted by (point, seed, variant) whatever order the runs finished
    in, so statistics over them are deterministic."""
    manifest = read_manifest(root) if manifest is None else manifest
    schema = _schema_of(manifest)
    folder = root / ROWS
    try:
        entries = sorted(p for p in folder.iterdir() if not p.name.startswith("."))
    except (FileNotFoundError, NotADirectoryError):
        entries = []
    except OSError as exc:
        raise UserError(f"{folder}: cannot read: {exc.strerror}") from None
    tables, bad, parts = [], [], []
    for p in entries:
        try:
            if not (p.name.startswith("part-") and p.name.endswith(".parquet")) or p.is_symlink() or not p.is_file():
                raise ValueError("not a part file")
            tables.append(pq.read_table(p, schema=schema))
            parts.append(p)
        except (OSError, ValueError, pa.ArrowException):
            bad.append(p)
    table = pa.concat_tables(tables) if tables else schema.empty_table()
    keys = list(zip(table.column("point").to_pylist(), table.column("variant").to_pylist(),
                    table.column("seed").to_pylist()))
    first: dict[tuple, int] = {}
    for i, k in enumerate(keys):
        first.setdefault(k, i)
    dup = len(keys) - len(first)
    if dup:
        table = table.take(sorted(first.values()))
    table = table.sort_by([("point", "ascending"), ("seed", "ascending"), ("variant", "ascending")])
    return Scan(table, bad, dup, parts)


def read_rows(root: Path, manifest: dict | None = None) -> pa.Table:
    """The rows of :func:`scan_rows` (readable part files, duplicates dropped, sorted)."""
    return scan_rows(root, manifest).table


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _flush_seconds() -> float:
    text = os.environ.get("PANTILT_MJ_SWEEP_FLUSH_S")
    if text is None:
        return FLUSH_SECONDS
    try:
        value = float(text)
    except ValueError:
        value = -1.0
    if not value >= 0:
        raise UserError(f"PANTILT_MJ_SWEEP_FLUSH_S: must be a number of seconds >= 0, got {text!r}")
    return value


class Store:
    """An open store: ``add`` rows as tasks finish; they reach disk in batches (``flush``)."""

    def __init__(self, root: Path, final: Path, sweep: Sweep, manifest: dict, created: bool = False,
                 repair: bool = False) -> None:
        self.root, self.final, self.sweep, self.manifest = root, final, sweep, manifest
        for name in (ROWS, "damaged", MANIFEST, POINTS):  # resume and --repair follow no link in the store
            problem = link_problem(root, root / name)
            if problem:
                raise UserError(f"{root / name}: {problem}; refused")
        self.created = created  # this store was started now (not resumed)
        self.schema = _schema_of(manifest)
        scan = scan_rows(root, manifest)
        if scan.damage():
            if not repair:
                raise UserError(f"{root}: damaged store: {scan.damage()}; --resume --repair sets it aside and "
                                "reruns the missing rows")
            self._repair(scan)
        table = scan.table
        self.done: set[tuple[int, str, int]] = set(zip(table.column("point").to_pylist(),
                                                       table.column("variant").to_pylist(),
                                                       table.column("seed").to_pylist()))
        self._buf: list[dict] = []
        self._last = time.monotonic()
        self._every = _flush_seconds()

    def _repair(self, scan: Scan) -> None:
        """Unreadable files moved to ``DIR/damaged/`` (nothing deleted), duplicates dropped by rewriting the
        readable rows as one part file (written before the old parts go); the missing rows then rerun."""
        if scan.duplicates:
            self._write_part(scan.table)
            for p in scan.parts:
                p.unlink()
        if scan.unreadable:
            damaged = self.root / "damaged"
            damaged.mkdir(exist_ok=True)
            for p in scan.unreadable:
                os.replace(p, damaged / p.name)
        print(f"note: {self.root}: repaired: {scan.damage()}" + (f" (moved to {self.root / 'damaged'})"
                                                                 if scan.unreadable else ""), file=sys.stderr)

    @property
    def record_dir(self) -> Path:
        return self.root / "rrd"

    def add(self, row: dict) -> None:
        key = (row["point"], row["variant"], row["seed"])
        if key in self.done:  # a task that ran twice (a worker lost after finishing it): keep the first
            return
        self.done.add(key)
        self._buf.append(row)
        if len(self._buf) >= FLUSH_ROWS or time.monotonic() - self._last >= self._every:
            self.flush()

    def flush(self) -> None:
        """Write the buffered rows as one Parquet file (temporary name, then renamed into place)."""
        self._last = time.monotonic()
        if not self._buf:
            return
        table = pa.Table.from_pylist(self._buf, schema=self.schema)
        try:
            self._write_part(table)
        except UserError:
            for r in self._buf:  # not stored: the next --resume runs them again
                self.done.discard((r["point"], r["variant"], r["seed"]))
            self._buf.clear()
            raise
        self._buf.clear()
        self._write_manifest()

    def _write_part(self, table: pa.Table) -> None:
        """One part file, staged under a hidden, unpredictable name (created exclusively) and renamed into
        place; a write error (a full disk) is a one-line UserError and leaves no file behind."""
        name = f"part-{time.time_ns():020d}-{uuid.uuid4().hex[:8]}.parquet"
        tmp = self.root / ROWS / f".{name}.tmp"
        try:
            fd = create_exclusive(tmp)
            with os.fdopen(fd, "wb") as f:
                pq.write_table(table, f)
                f.flush()
                os.fsync(f.fileno())
            os.chmod(tmp, 0o644 & ~_umask())
            os.replace(tmp, self.root / ROWS / name)
        except OSError as exc:
            tmp.unlink(missing_ok=True)
            room = no_room(exc)
            raise (DiskFull if room else UserError)(
                f"{self.root}: cannot write {table.num_rows} rows: {room or exc.strerror or exc}; the rows stored "
                "are whole, --resume runs the others") from None
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise

    def _write_manifest(self) -> None:
        self.manifest["rows_done"] = len(self.done)
        self.manifest["complete"] = len(self.done) >= self.manifest["rows_expected"]
        self.manifest["updated"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
        write_json(self.root / MANIFEST, self.manifest)

    def discard_if_empty(self) -> None:
        """Remove a store started now that holds no row (the cluster could not be reached)."""
        if self.created and not self.done and not self._buf:
            shutil.rmtree(self.root, ignore_errors=True)

    def close(self) -> Path:
        """Flush; a complete ``DIR.partial`` (from --force) then replaces ``DIR``. Returns where the store is."""
        self.flush()
        self._write_manifest()
        if self.root != self.final and self.manifest["complete"]:
            old = self.final.with_name(f".{self.final.name}.old-{uuid.uuid4().hex[:8]}")
            os.replace(self.final, old)
            os.replace(self.root, self.final)
            shutil.rmtree(old, ignore_errors=True)
            self.root = self.final
        return self.root


def _new_manifest(sweep: Sweep) -> dict:
    return {
        "sweep_file": str(sweep.path), "sweep_sha256": sweep.sweep_sha256,
        "base_file": str(sweep.base_path), "base_sha256": sweep.base_sha256,
        "version": __version__, "git_commit": git_commit(), "package_sha256": package_sha256(),
        "user_modules": sweep.user_modules,
        "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "description": sweep.spec.description,
        "variants": sweep.variants, "baseline": sweep.spec.baseline,
        "seeds": sorted({p.seed for p in sweep.points}),
        "points": len({p.point for p in sweep.points}),
        "axis_columns": sweep.columns,
        "axis_keys": {ax.column: ax.keys for ax in sweep.spec.axes},
        "plant_perturbation": sweep.spec.plant_perturbation,
        "rows_expected": len(sweep.points) * len(sweep.variants), "rows_done": 0, "complete": False,
    }


def _check_same(root: Path, manifest: dict, sweep: Sweep, allow_version_change: bool = False) -> None:
    here = {"version": __version__, "git_commit": git_commit()}
    changed = [k for k in here if manifest.get(k) != here[k]]
    if changed and not allow_version_change:
        k = changed[0]
        raise UserError(f"{root}: --resume: the store was written by {k.replace('_', ' ')} {manifest.get(k)}, this "
                        f"is {here[k]}; its rows may not mix with this one's (--allow-version-change resumes anyway)")
    if changed:
        manifest.setdefault("resumed_with", []).append(here)
    if manifest.get("sweep_sha256") != sweep.sweep_sha256:
        raise UserError(f"{root}: --resume: {sweep.path} changed since the sweep started "
                        f"(sha256 {sweep.sweep_sha256[:12]}, the store has {str(manifest.get('sweep_sha256'))[:12]})")
    if manifest.get("base_sha256") != sweep.base_sha256:
        raise UserError(f"{root}: --resume: the base scenario {sweep.base_path} changed since the sweep started")
    moved = changed_module(manifest.get("user_modules", {}), sweep.user_modules)
    if moved:
        raise UserError(f"{root}: --resume: the controller module {moved} since the sweep started "
                        "(resuming would mix two versions of it; --force starts the sweep afresh)")


def changed_module(then: dict[str, str], now: dict[str, str]) -> str:
    """'PATH changed' (or 'is new', 'is gone') for the first user module whose sha256 differs between two
    {path: sha256} records; '' when they agree."""
    for path in sorted(set(then) | set(now)):
        if then.get(path) != now.get(path):
            return f"{path} {'is new' if path not in then else 'is gone' if path not in now else 'changed'}"
    return ""


def _points_table(sweep: Sweep) -> list[dict]:
    return [{"point": p.point, "seed": p.seed, "values": p.values, "plant": p.plant, "overrides": p.overrides}
            for p in sweep.points]


def _start(root: Path, sweep: Sweep) -> dict:
    """A new store's folder, point list and manifest; refused (a full disk), it leaves none of them."""
    try:
        (root / ROWS).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"{root}: cannot create the sweep folder: {exc.strerror}") from None
    try:
        if not os.access(root, os.W_OK):
            raise UserError(f"{root}: sweep folder is not writable")
        manifest = _new_manifest(sweep)
        write_json(root / POINTS, _points_table(sweep))  # the expanded point list first
        write_json(root / MANIFEST, manifest)
    except BaseException:
        shutil.rmtree(root / ROWS, ignore_errors=True)
        for name in (POINTS, MANIFEST):
            (root / name).unlink(missing_ok=True)
        try:
            root.rmdir()  # unless the lock (or anything else) is in it: the lock removes the folder it made
        except OSError:
            pass
        raise
    return manifest


def open_store(out: Path, sweep: Sweep, resume: bool, force: bool, repair: bool = False,
               allow_version_change: bool = False) -> Store:
    """The store to write ``sweep`` into, after the --resume / --force checks (one-line UserError).
    ``repair``: a damaged store is repaired (:meth:`Store._repair`) rather than refused;
    ``allow_version_change``: a store of another version or commit is resumed rather than refused."""
    cont = {"repair": repair, "allow_version_change": allow_version_change}
    partial = out.with_name(out.name + ".partial")
    try:
        exists = out.exists() and (not out.is_dir() or any(p.name != LOCK_NAME for p in out.iterdir()))
    except OSError as exc:  # a name too long, a folder that cannot be read
        raise UserError(f"--out: {str(out)[:200]}: {exc.strerror or exc}") from None
    if exists and not (out / MANIFEST).is_file():
        raise UserError(f"{out}: exists and is not a sweep store (choose another --out)")
    if not exists:
        if partial.exists() and force:
            raise UserError(f"{partial}: an unfinished --force sweep whose target is gone; remove it or move it to {out}")
        return Store(out, out, sweep, _start(out, sweep), created=True)
    if force:
        if partial.exists():
            if not resume:
                raise UserError(f"{partial}: an unfinished --force sweep is there (add --resume to continue it, "
                                "or remove it)")
            return _resumed(partial, out, sweep, **cont)
        return Store(partial, out, sweep, _start(partial, sweep), created=True)
    if not resume:
        raise UserError(f"{out}: a sweep store exists (--resume continues it, --force replaces it once the new "
                        "sweep is complete)")
    return _resumed(out, out, sweep, **cont)


def _resumed(where: Path, out: Path, sweep: Sweep, repair: bool, allow_version_change: bool) -> Store:
    """The store at ``where`` (bound for ``out``), continued: refused if the sweep or its base changed, or
    (unless allowed) the package version or commit."""
    manifest = read_manifest(where)
    _check_same(where, manifest, sweep, allow_version_change)
    return Store(where, out, sweep, manifest, repair=repair)
