"""``pantilt-mj tune``'s folder as a store: checked before any work, locked while a tune writes, and its study
recognised (read-only) and compared with its manifest before Optuna opens it for writing.

* **The folder** (:func:`check_folder`): ``--out`` must be a folder (or where one can be made); every name
  tune writes (:data:`NAMES`: the study and SQLite's side files, the outputs, the lock) must be absent or a
  plain file: a link (dangling or not), a folder or a FIFO there is refused before anything is read or
  imported. ``--out`` itself may be a link, as the writer's root may (:mod:`pantilt_mj.output.files`).
* **The lock**: :class:`pantilt_mj.output.lock.Lock` on the folder (holder, pid, host, stale takeover), so two
  tunes of one study are one after the other, never interleaved.
* **The study** (:func:`read_study`): ``study.db`` is opened read-only (``file:…?mode=ro``) and must be an
  Optuna database with a study named ``tune`` whose attributes this tool wrote (budgets: two positive numbers
  per axis); anything else (an empty file, random bytes, a truncated file, another program's database) is
  refused in one line and left as it was.
* **The manifest** (:func:`manifest`, :func:`manifest_change`): what the study began with (each scenario's
  merged table and its sha256, the variant's controller kinds, the tuning set, sampler, seed, budgets), stored
  in the study's ``manifest`` attribute and compared on ``--resume``: the first difference is named.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import sqlite3
import stat
from pathlib import Path
from urllib.parse import quote

from ..errors import UserError
from ..output.lock import LOCK_NAME

__all__ = ["STUDY_FILE", "NAMES", "OUTPUTS", "check_folder", "read_study", "manifest", "manifest_change",
           "table_sha256",
           "check_space"]

STUDY_FILE = "study.db"
#: the files a tune writes beside its study
OUTPUTS = ("tune.json", "tuned.toml", "convergence.png")
#: every name a tune writes under --out: the study, SQLite's side files, the outputs and the lock
NAMES = (STUDY_FILE, f"{STUDY_FILE}-journal", f"{STUDY_FILE}-wal", f"{STUDY_FILE}-shm", *OUTPUTS, LOCK_NAME)
_OPTUNA_TABLES = {"studies", "study_user_attributes", "trials", "version_info"}
_SQLITE_MAGIC = b"SQLite format 3\x00"
MANIFEST_FORMAT = 1


def _short(path: Path | str, n: int = 160) -> str:
    text = str(path)
    return text if len(text) <= n else text[: n - 40] + "..." + text[-30:]


def _lstat(path: Path) -> os.stat_result | None:
    """``os.lstat`` (None where nothing is there); any other error a one-line UserError."""
    try:
        return os.lstat(path)
    except FileNotFoundError:
        return None
    except OSError as exc:  # a name too long, a file on the way (file/sub), a folder that cannot be read
        raise UserError(f"--out: {_short(path)}: {exc.strerror or exc}") from None


def _kind(st: os.stat_result) -> str:
    m = st.st_mode
    return ("a symbolic link" if stat.S_ISLNK(m) else "a folder" if stat.S_ISDIR(m) else
            "a FIFO" if stat.S_ISFIFO(m) else "a socket" if stat.S_ISSOCK(m) else "a device" if
            (stat.S_ISCHR(m) or stat.S_ISBLK(m)) else "not a plain file")


def check_folder(out: Path, resume: bool) -> None:
    """Refuse (one-line UserError) an ``out`` that cannot hold a tune's study: not a folder, a folder that
    cannot be written, a non-file at any of :data:`NAMES`, a study there without ``resume`` or none with it.
    Reads nothing but the folder's entries; follows no link under ``out``."""
    st = _lstat(out)
    if st is not None:
        try:
            is_dir = out.is_dir()  # --out itself may be a link to a folder
        except OSError as exc:
            raise UserError(f"--out: {_short(out)}: {exc.strerror or exc}") from None
        if not is_dir:
            raise UserError(f"--out: {_short(out)} is {'a file' if stat.S_ISREG(st.st_mode) else _kind(st)}, "
                            "not a folder")
        if not os.access(out, os.W_OK | os.X_OK):
            raise UserError(f"--out: {_short(out)}: the folder is not writable")
        for name in NAMES:
            there = _lstat(out / name)
            if there is not None and not stat.S_ISREG(there.st_mode):
                raise UserError(f"--out: {_short(out / name)} is {_kind(there)}; refused (tune writes a plain "
                                "file there and follows no link under --out)")
    else:
        folder = out.parent
        while _lstat(folder) is None:  # the first existing ancestor decides
            if folder == folder.parent:
                break
            folder = folder.parent
        if not folder.is_dir():
            raise UserError(f"--out: cannot create {_short(out)}: {_short(folder)} is not a folder")
        if not os.access(folder, os.W_OK | os.X_OK):
            raise UserError(f"--out: cannot create {_short(out)}: {_short(folder)} is not writable")
        for part in out.parts:
            if len(os.fsencode(part)) > 255:
                raise UserError(f"--out: {_short(out)}: a name longer than 255 bytes")
    db = out / STUDY_FILE
    has = st is not None and _lstat(db) is not None
    if has and not resume:
        raise UserError(f"--out: {_short(db)} exists (use --resume to add trials to it, or another --out)")
    if resume and not has:
        raise UserError(f"--resume: no study in {_short(out)} ({STUDY_FILE} not found)")


def _not_ours(db: Path, why: str) -> UserError:
    return UserError(f"--resume: {_short(db)} is {why}, not a study of pantilt-mj tune; left as it is "
                     "(tune into another --out)")


def read_study(db: Path, study_name: str) -> dict[str, object]:
    """The user attributes of study ``study_name`` in ``db``, read without writing anything (SQLite
    ``mode=ro``, no link followed); a one-line UserError unless ``db`` is an Optuna database holding that
    study with this tool's attributes (budgets: two positive finite numbers each)."""
    try:
        fd = os.open(db, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise UserError(f"--resume: {_short(db)}: cannot read: {exc.strerror or exc}") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise _not_ours(db, _kind(st))
        head = os.read(fd, len(_SQLITE_MAGIC))
    finally:
        os.close(fd)
    if st.st_size == 0:
        raise _not_ours(db, "an empty file")
    if head != _SQLITE_MAGIC:
        raise _not_ours(db, "not an SQLite database")
    try:
        con = sqlite3.connect(f"file:{quote(str(db.absolute()))}?mode=ro", uri=True)
    except sqlite3.Error as exc:
        raise _not_ours(db, f"unreadable ({exc})") from None
    try:
        tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
        if not _OPTUNA_TABLES <= tables:
            raise _not_ours(db, "another program's SQLite database (no Optuna tables)")
        row = con.execute("SELECT study_id FROM studies WHERE study_name = ?", (study_name,)).fetchone()
        if row is None:
            raise _not_ours(db, f"an Optuna database without a study named {study_name!r}")
        attrs = {}
        for key, value in con.execute("SELECT key, value_json FROM study_user_attributes WHERE study_id = ?",
                                      (row[0],)):
            attrs[key] = json.loads(value)
    except sqlite3.Error as exc:  # truncated, malformed
        raise _not_ours(db, f"unreadable ({' '.join(str(exc).split())})") from None
    except (ValueError, TypeError) as exc:
        raise _not_ours(db, f"unreadable (an attribute is not JSON: {exc})") from None
    finally:
        con.close()
    for key in ("torque_budget", "chatter_budget"):
        if not _budget_ok(attrs.get(key)):
            raise _not_ours(db, f"a study whose {key} is {_short(repr(attrs.get(key)), 60)} (two positive numbers "
                            "expected)")
    if not isinstance(attrs.get("tuning_set"), dict):
        raise _not_ours(db, "a study without its tuning set")
    return attrs


def _budget_ok(v: object) -> bool:
    return (isinstance(v, list) and len(v) == 2 and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                         and math.isfinite(x) and x > 0 for x in v))


def _plain(obj: object) -> object:
    """``obj`` as JSON gives it back (what Optuna stores): a TOML date becomes its text."""
    return json.loads(json.dumps(obj, sort_keys=True, default=str))


def table_sha256(table: dict) -> str:
    """sha256 of a scenario's merged table (canonical JSON: sorted keys)."""
    return hashlib.sha256(json.dumps(table, sort_keys=True, default=str).encode()).hexdigest()


def manifest(tset, sampler: str, seed: int, torque: list[float],  # noqa: ANN001 - a TuneSet
             chatter: list[float]) -> dict[str, object]:
    """What a study begins with: each scenario (path, name, merged table and its sha256), the variant's
    controller kind in each, the tuning set, the sampler and its seed, the budgets (N·m per axis)."""
    return _plain({
        "format": MANIFEST_FORMAT, "tool": "pantilt-mj tune",
        "scenarios": [{"path": str(sc.path), "name": sc.name, "sha256": table_sha256(sc.raw), "table": sc.raw}
                      for sc in tset.scenarios],
        "variant": tset.variant, "kinds": [sc.controller_for(tset.variant).kind for sc in tset.scenarios],
        "seeds": tset.seeds, "plant_perturbation": tset.plant_perturbation, "duration": tset.duration,
        "sampler": sampler, "seed": seed, "torque_budget": list(torque), "chatter_budget": list(chatter)})


def _first_difference(a: object, b: object, key: str = "") -> str | None:
    """The first dotted key where two tables differ (``plant.J``), or None."""
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b), key=str):
            sub = f"{key}.{k}" if key else str(k)
            if k not in a or k not in b:
                return sub
            d = _first_difference(a[k], b[k], sub)
            if d is not None:
                return d
        return None
    return None if a == b else (key or "(the table)")


def _at(table: object, key: str) -> object:
    for part in key.split("."):
        if not isinstance(table, dict) or part not in table:
            return "(none)"
        table = table[part]
    return table


def manifest_change(stored: dict, now: dict) -> str:
    """What differs between a study's stored manifest and this tune's (its budgets, sampler and seed as
    the study's), in words, or ``""``."""
    was, now_sc = stored.get("scenarios") or [], now["scenarios"]
    if [s.get("path") for s in was] != [s["path"] for s in now_sc]:
        return f"its scenarios were {[s.get('path') for s in was]}, now {[s['path'] for s in now_sc]}"
    for s, n, k0, k1 in zip(was, now_sc, stored.get("kinds") or [], now["kinds"]):
        if k0 != k1:
            return f"variant {now['variant']!r} of {n['path']} was controller kind {k0!r}, now {k1!r}"
    for s, n in zip(was, now_sc):
        if s.get("name") != n["name"]:
            return f"{n['path']}: name was {s.get('name')!r}, now {n['name']!r}"
        if s.get("sha256") != n["sha256"]:
            key = _first_difference(s.get("table"), n["table"]) or "(its text)"
            return (f"{n['path']}: {key} was {_short(repr(_at(s.get('table'), key)), 60)}, now "
                    f"{_short(repr(_at(n['table'], key)), 60)}")
    for k in ("variant", "seeds", "plant_perturbation", "duration"):
        if stored.get(k) != now[k]:
            return f"{k} was {stored.get(k)!r}, now {now[k]!r}"
    return ""


def check_space(space: tuple, kind: str) -> None:  # noqa: ANN001 - Tunables
    """Refuse (one line) a search space Optuna cannot draw from: no key, an entry that tunes nothing, ranges
    of unequal lengths, a bound that is not a finite number > 0 (log-uniform), low > high, a name twice."""
    if not space:
        raise UserError(f"--variant: controller kind {kind!r} declares no tunable keys")
    seen: set[str] = set()
    for t in space:
        where = f"controller kind {kind!r}: tunable {getattr(t, 'key', t)!r}"
        low, high = getattr(t, "low", None), getattr(t, "high", None)
        if not isinstance(getattr(t, "key", None), str) or not t.key.strip():
            raise UserError(f"{where}: its key must be a name")
        if not isinstance(low, (tuple, list)) or not isinstance(high, (tuple, list)):
            raise UserError(f"{where}: low and high must be tuples of numbers, got {low!r} and {high!r}")
        if not low:
            raise UserError(f"{where}: empty range (tunes nothing)")
        if len(low) != len(high):
            raise UserError(f"{where}: low has {len(low)} entries, high {len(high)}")
        for i, (lo, hi) in enumerate(zip(low, high)):
            for name, v in (("low", lo), ("high", hi)):
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                    raise UserError(f"{where}: {name}[{i}] = {v!r}; the bounds must be finite numbers > 0 "
                                    "(drawn log-uniform)")
            if lo > hi:
                raise UserError(f"{where}: low[{i}] = {lo!r} > high[{i}] = {hi!r}")
        for n in t.names():
            if n in seen:
                raise UserError(f"{where}: parameter {n!r} declared twice")
            seen.add(n)
