"""The sweep store: one Parquet dataset of result rows under ``DIR/rows/``, plus a manifest.

Layout of ``DIR/``::

    manifest.json   sweep and base-scenario hashes, package version, git commit, schema, progress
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

import json
import os
import shutil
import subprocess
import time
import uuid
from pathlib import Path

import pyarrow as pa
import pyarrow.dataset as ds
import pyarrow.parquet as pq

from .. import __version__
from ..errors import UserError
from ..plant.model import JOINTS
from ..output.lock import LOCK_NAME
from ..output.report import write_json
from .spec import Sweep, perturbation_columns

__all__ = ["METRICS", "row_schema", "Store", "open_store", "read_rows", "read_manifest", "git_commit"]

# Per-axis scalar columns ``<axis>_<name>`` taken from a run's metrics.
METRICS = ("worst_e_deg", "rms_e_deg", "rms_tau", "chatter_tau", "last_period_rms_e_deg",
           "J_hat", "Fs_hat", "J_true", "Fs_true", "saturation_fraction")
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


def read_manifest(root: Path) -> dict:
    """``DIR/manifest.json``; a one-line UserError when DIR is not a sweep store."""
    path = root / MANIFEST
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise UserError(f"{root}: not a sweep store (no {MANIFEST})") from None
    except (OSError, json.JSONDecodeError) as exc:
        raise UserError(f"{path}: unreadable manifest: {exc}") from None


def _schema_of(manifest: dict) -> pa.Schema:
    return row_schema(manifest["axis_columns"])


def read_rows(root: Path, manifest: dict | None = None) -> pa.Table:
    """Every stored row of the store at ``root``, sorted by (point, seed, variant) whatever order the
    runs finished in, so statistics over them are deterministic (hidden temporary files are ignored)."""
    manifest = read_manifest(root) if manifest is None else manifest
    schema = _schema_of(manifest)
    rows = root / ROWS
    if not rows.is_dir() or not any(rows.glob("part-*.parquet")):
        return schema.empty_table()
    table = ds.dataset(str(rows), schema=schema, format="parquet").to_table()
    return table.sort_by([("point", "ascending"), ("seed", "ascending"), ("variant", "ascending")])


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

    def __init__(self, root: Path, final: Path, sweep: Sweep, manifest: dict, created: bool = False) -> None:
        self.root, self.final, self.sweep, self.manifest = root, final, sweep, manifest
        self.created = created  # this store was started now (not resumed)
        self.schema = _schema_of(manifest)
        table = read_rows(root, manifest)
        keys = zip(table.column("point").to_pylist(), table.column("variant").to_pylist(),
                   table.column("seed").to_pylist())
        self.done: set[tuple[int, str, int]] = set(keys)
        if len(self.done) != table.num_rows:
            raise UserError(f"{root}: the store holds duplicate rows ({table.num_rows} rows, "
                            f"{len(self.done)} distinct)")
        self._buf: list[dict] = []
        self._last = time.monotonic()
        self._every = _flush_seconds()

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
        name = f"part-{time.time_ns():020d}-{uuid.uuid4().hex[:8]}.parquet"
        tmp = self.root / ROWS / f".{name}.tmp"
        pq.write_table(table, tmp)
        os.replace(tmp, self.root / ROWS / name)
        self._buf.clear()
        self._write_manifest()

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
        "version": __version__, "git_commit": git_commit(),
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


def _check_same(root: Path, manifest: dict, sweep: Sweep) -> None:
    if manifest.get("sweep_sha256") != sweep.sweep_sha256:
        raise UserError(f"{root}: --resume: {sweep.path} changed since the sweep started "
                        f"(sha256 {sweep.sweep_sha256[:12]}, the store has {str(manifest.get('sweep_sha256'))[:12]})")
    if manifest.get("base_sha256") != sweep.base_sha256:
        raise UserError(f"{root}: --resume: the base scenario {sweep.base_path} changed since the sweep started")


def _points_table(sweep: Sweep) -> list[dict]:
    return [{"point": p.point, "seed": p.seed, "values": p.values, "plant": p.plant, "overrides": p.overrides}
            for p in sweep.points]


def _start(root: Path, sweep: Sweep) -> dict:
    try:
        (root / ROWS).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"{root}: cannot create the sweep folder: {exc.strerror}") from None
    if not os.access(root, os.W_OK):
        raise UserError(f"{root}: sweep folder is not writable")
    manifest = _new_manifest(sweep)
    write_json(root / POINTS, _points_table(sweep))  # the expanded point list first
    write_json(root / MANIFEST, manifest)
    return manifest


def open_store(out: Path, sweep: Sweep, resume: bool, force: bool) -> Store:
    """The store to write ``sweep`` into, after the --resume / --force checks (one-line UserError)."""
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
            return _resumed(partial, out, sweep)
        return Store(partial, out, sweep, _start(partial, sweep), created=True)
    if not resume:
        raise UserError(f"{out}: a sweep store exists (--resume continues it, --force replaces it once the new "
                        "sweep is complete)")
    return _resumed(out, out, sweep)


def _resumed(where: Path, out: Path, sweep: Sweep) -> Store:
    """The store at ``where`` (bound for ``out``), continued: refused if the sweep or its base changed."""
    manifest = read_manifest(where)
    _check_same(where, manifest, sweep)
    return Store(where, out, sweep, manifest)
