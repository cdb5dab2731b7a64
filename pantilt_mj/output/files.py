"""Transactional outputs: what a command writes appears whole, all at once, or not at all.

Every file a command writes goes through one :class:`Outputs` transaction:

1. **declare** every target first (:meth:`Outputs.add`, or :meth:`Outputs.discard` for a
   file the command makes obsolete): each is checked (exists without ``force``, a folder
   in the way, a file where a folder should be, a folder that cannot be written) before
   anything is touched, so a refused command leaves no trace, not even an empty folder;
2. **stage**: each file is written to a temporary name beside its target,
   ``.STEM.tmp-PID-RANDOM.EXT``, created exclusively (``O_CREAT | O_EXCL | O_NOFOLLOW``: a
   file or link planted under that name is never written through) (:meth:`Outputs.stage`,
   :meth:`Outputs.write_bytes`, :meth:`Outputs.write_json`, :meth:`Outputs.write_text`);
3. **commit** (:meth:`Outputs.commit`): every staged file is checked to still be a plain file,
   fsynced, given mode 0644 (less the umask) and renamed onto its target (a rename replaces a
   link at the target, never the file it points to), the discarded files are removed, and any
   ``NAME.partial.EXT`` left by an earlier interrupted command for the same targets goes;
   or **commit_partial** (Ctrl-C): the staged files become ``NAME.partial.EXT``
   (``run.partial.rrd``, ``metrics.partial.json``) and the previous results stay as they
   were; or **abort** (refusal, error, full disk): the staged files and the folders this
   transaction created are removed.

Given a ``root`` (the command's ``--out``), every target is checked to lie inside it, and no folder
or file under it on the way to a target may be a symbolic link: nothing is written or deleted
through a link (checked when declared and again at commit).

A ``kill -9`` leaves only ``.STEM.tmp-PID-RANDOM.EXT`` files, which block nothing and are removed by
the next command that writes the same target (once their process is gone), and the command's lock
(:mod:`pantilt_mj.output.lock`), which the next command takes over. Write errors
(a full disk, ``ulimit -f``: EFBIG, ENOSPC) become a one-line :class:`UserError`.

Used as a context manager, a transaction commits on a normal exit, commits partial files
on KeyboardInterrupt and aborts on any other exception::

    with Outputs(force=args.force) as out:
        out.add(folder / "sweep.json")          # validate every target first
        result = compute()                       # ... then the work
        out.write_json(folder / "sweep.json", result)

For a single file, :func:`atomic_write_bytes` / :func:`atomic_write_text` /
:func:`atomic_write_json` do all three steps.
"""

from __future__ import annotations

import json
import os
import re
import secrets
import stat
from pathlib import Path
from types import TracebackType

from ..errors import DiskFull, UserError, no_room

__all__ = ["Outputs", "partial_path", "temp_path", "atomic_write_bytes", "atomic_write_text", "atomic_write_json",
           "FILE_MODE", "room_problem", "create_exclusive", "link_problem", "alive", "write_error"]

FILE_MODE = 0o644  # every output, less the umask (mkstemp's 0600 would survive a rename)


def temp_path(target: Path) -> Path:
    """A fresh, unpredictable staging name of ``target``: hidden, beside it, its suffix kept
    (``.run.tmp-PID-RANDOM.rrd``)."""
    return target.with_name(f".{target.stem}.tmp-{os.getpid()}-{secrets.token_hex(8)}{target.suffix}")


def create_exclusive(path: Path, mode: int = 0o600) -> int:
    """Open a new file at ``path`` for writing, exclusively: never an existing file, never through a link.

    Returns the descriptor; a one-line :class:`UserError` when the name is taken or cannot be created."""
    try:
        return os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | getattr(os, "O_CLOEXEC", 0),
                       mode)
    except FileExistsError:
        raise UserError(f"{path}: a file or link is already there (not written through)") from None
    except OSError as exc:
        raise write_error(path, exc) from None


def _plain_file(fd: int, path: Path) -> None:
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        raise UserError(f"{path}: the staged file was replaced by something else (not committed)")


def link_problem(root: Path, target: Path) -> str:
    """Why ``target`` may not be written or deleted under ``root``, or ``""``.

    It must lie inside ``root`` once ``..`` and links are resolved, and no existing folder or file
    between ``root`` and it may be a symbolic link (``root`` itself may be one)."""
    try:
        rel = Path(os.path.abspath(target)).relative_to(os.path.abspath(root))
    except ValueError:
        return f"outside the output folder {root}"
    p = Path(os.path.abspath(root))
    for part in rel.parts:
        p = p / part
        try:
            st = os.lstat(p)
        except FileNotFoundError:
            break
        except OSError as exc:
            return f"cannot read {_short(p)}: {exc.strerror}"
        if stat.S_ISLNK(st.st_mode):
            return f"{p} is a symbolic link (nothing is written or deleted through a link under {root})"
    try:
        inside = (target.parent.resolve() / target.name).is_relative_to(root.resolve())
    except (OSError, RuntimeError) as exc:  # a link loop, a name too long
        return f"cannot resolve: {getattr(exc, 'strerror', None) or exc}"
    return "" if inside else f"outside the output folder {root}"


def partial_path(target: Path) -> Path:
    """Where an interrupted command leaves ``target``: ``run.rrd`` → ``run.partial.rrd``."""
    return target.with_name(f"{target.stem}.partial{target.suffix}")


def _file_mode() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return FILE_MODE & ~umask


def alive(pid: int) -> bool:
    """Whether process ``pid`` runs on this host."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):
        return True
    return True


def _clean_stale(target: Path) -> None:
    """Remove ``.STEM.tmp-PID.EXT`` files of ``target`` whose process no longer runs (a ``kill -9``)."""
    pattern = re.compile(rf"^\.{re.escape(target.stem)}\.tmp-(\d+)(?:-[0-9a-f]+)?{re.escape(target.suffix)}$")
    try:
        entries = list(target.parent.iterdir())
    except OSError:
        return
    for p in entries:
        m = pattern.match(p.name)
        if m and int(m.group(1)) != os.getpid() and not alive(int(m.group(1))):
            p.unlink(missing_ok=True)


def write_error(path: Path, exc: OSError) -> UserError:
    """The one-line error of a failed write of ``path`` (a full disk, a file size limit: :class:`DiskFull`)."""
    room = no_room(exc)
    return (DiskFull if room else UserError)(f"{_short(path)}: cannot write: {room or exc.strerror or exc}; "
                                             "nothing was replaced")


#: s a viewer (``--connect``, ``--live``) has to answer before a command gives up (output.recording.viewer_problem)
DEFAULT_CONNECT_TIMEOUT = 5.0


def room_problem(folder: Path, nbytes: int, held: int = 0) -> str:
    """Why about ``nbytes`` more cannot be written in ``folder``, or ``""``.

    Checks the process's file size limit (``ulimit -f``) against ``held + nbytes``, ``held`` the bytes
    the file being written already holds, and the free space of the folder's file system against
    ``nbytes``. A writer that cannot report its own write errors cleanly (rerun-sdk's file sink can
    hang when its first write fails) asks this before it starts.
    """
    try:
        import resource
    except ImportError:  # not POSIX: no file size limit to ask about
        resource = None  # type: ignore[assignment]
    if resource is not None:
        soft, _ = resource.getrlimit(resource.RLIMIT_FSIZE)
        if soft != resource.RLIM_INFINITY and soft < held + nbytes:
            return f"the file size limit is {_amount(soft)}, about {_amount(held + nbytes)} are needed"
    try:
        st = os.statvfs(folder)
    except (OSError, AttributeError):
        return ""
    free = st.f_bavail * st.f_frsize
    if free < nbytes:
        return f"{_amount(free)} free on the disk, about {_amount(nbytes)} are needed"
    return ""


def _amount(nbytes: int) -> str:
    """``nbytes`` as a reader takes it in: bytes below 1 MB, else whole MB (10⁶ bytes) with thousands separators."""
    return f"{nbytes} bytes" if nbytes < 1_000_000 else f"{nbytes / 1e6:,.0f} MB"


def check_target(target: Path, force: bool, root: Path | None = None) -> None:
    """Raise a one-line :class:`UserError` unless ``target`` can be written (created or, with force, replaced),
    and, given ``root``, lies inside it with no link on the way (:func:`link_problem`)."""
    if root is not None:
        problem = link_problem(root, target)
        if problem:
            raise UserError(f"{target}: refused: {problem}")
    try:
        _check_target(target, force)
    except OSError as exc:  # a name or path too long for the file system, a permission on the way
        raise UserError(f"{_short(target)}: cannot write: {exc.strerror or exc}") from None


def _short(path: Path) -> str:
    text = str(path)
    return text if len(text) <= 200 else text[:120] + "..." + text[-60:]


def _check_target(target: Path, force: bool) -> None:
    if target.is_dir():
        raise UserError(f"{target}: is a folder, not a file")
    partial = partial_path(target)  # where a Ctrl-C would leave it: a planted non-file there is refused now
    if partial.is_symlink() or (partial.exists() and not partial.is_file()):
        raise UserError(f"{partial}: is {'a link' if partial.is_symlink() else 'not a file'} where an interrupted "
                        "run would leave its partial file; refused (remove it)")
    if target.exists() and not force:
        raise UserError(f"{target}: exists (use --force to overwrite)")
    folder = target.parent
    while not folder.exists():  # the first existing ancestor decides
        if folder.is_symlink():
            raise UserError(f"{folder}: a broken link where the output folder should be")
        folder = folder.parent
    if not folder.is_dir():
        raise UserError(f"{target}: cannot write: {folder} is a file, not a folder")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise UserError(f"{target}: cannot write: folder {folder} is not writable")


class Outputs:
    """One command's output files, staged beside their targets and committed together (module docstring)."""

    def __init__(self, force: bool = False, root: Path | None = None) -> None:
        self.force = force
        self.root = None if root is None else Path(root)
        self._targets: list[Path] = []
        self._discards: list[Path] = []
        self._staged: dict[Path, Path] = {}
        self._created: list[Path] = []  # folders this transaction made, deepest last
        self._done = False

    # -- declare ----------------------------------------------------------------------

    def add(self, *targets: Path) -> None:
        """Declare output files; each is checked now (one-line UserError), nothing is touched."""
        for t in targets:
            t = Path(t)
            check_target(t, self.force, self.root)
            if t not in self._targets:
                self._targets.append(t)

    def discard(self, *targets: Path) -> None:
        """Declare files this command makes obsolete (e.g. an old recording under ``--no-record``).

        They are removed at commit, only if the command completes; without ``force`` an
        existing one refuses the command like any other output would.
        """
        for t in targets:
            t = Path(t)
            self._check_inside(t)
            if t.exists():
                check_target(t, self.force)
            self._discards.append(t)  # at commit: the file, and a partial one of an interrupted command

    @property
    def targets(self) -> list[Path]:
        return list(self._targets)

    # -- stage ------------------------------------------------------------------------

    def stage(self, target: Path) -> Path:
        """The temporary path to write ``target`` to (its folder is created); write there, then commit."""
        target = Path(target)
        if target in self._discards:  # declared obsolete, written after all (a run's error.txt)
            self._discards.remove(target)
        if target not in self._targets:
            self.add(target)
        if target in self._staged:
            return self._staged[target]
        self._mkdirs(target.parent)
        self._check_inside(target)
        _clean_stale(target)
        tmp = temp_path(target)
        os.close(create_exclusive(tmp))
        self._staged[target] = tmp
        return tmp

    def write_bytes(self, target: Path, data: bytes) -> None:
        tmp = self.stage(target)
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_TRUNC | os.O_NOFOLLOW)
        except OSError as exc:
            raise write_error(Path(target), exc) from None
        try:
            _plain_file(fd, tmp)
            with os.fdopen(fd, "wb", closefd=False) as f:
                f.write(data)
        except OSError as exc:
            raise write_error(Path(target), exc) from None
        finally:
            os.close(fd)

    def write_text(self, target: Path, text: str) -> None:
        self.write_bytes(target, text.encode("utf-8"))

    def write_json(self, target: Path, obj: object) -> None:
        """JSON with two-space indents and no NaN (a NaN metric is a bug, not a value)."""
        self.write_text(target, json.dumps(obj, indent=2, allow_nan=False) + "\n")

    # -- finish -----------------------------------------------------------------------

    def commit(self) -> list[Path]:
        """Rename every staged file onto its target, drop the discarded ones and stale partials; return the targets."""
        for t in [*self._staged, *self._discards]:
            self._check_inside(t)  # again: nothing swapped for a link since it was declared
        self._finish_files()
        for target, tmp in self._staged.items():
            os.replace(tmp, target)
            partial_path(target).unlink(missing_ok=True)
        for t in self._discards:
            t.unlink(missing_ok=True)
            partial_path(t).unlink(missing_ok=True)
        self._sync_folders()
        self._done = True
        return list(self._staged)

    def commit_partial(self) -> list[Path]:
        """An interrupted command: staged files become ``NAME.partial.EXT``; the previous results stay."""
        try:
            self._finish_files()
        except UserError:
            self.abort()
            raise
        out = []
        for target, tmp in self._staged.items():
            os.replace(tmp, partial_path(target))
            out.append(partial_path(target))
        self._sync_folders()
        self._done = True
        return out

    def abort(self) -> None:
        """Remove the staged files and the folders this transaction created; the targets are untouched."""
        for tmp in self._staged.values():
            try:
                tmp.unlink(missing_ok=True)
            except OSError:
                pass
        for d in reversed(self._created):
            try:
                d.rmdir()  # only if empty
            except OSError:
                pass
        self._staged.clear()
        self._done = True

    def __enter__(self) -> Outputs:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if self._done:
            return
        if exc_type is None:
            try:
                self.commit()
            except BaseException:
                self.abort()
                raise
        elif issubclass(exc_type, KeyboardInterrupt) and self._staged:
            self.commit_partial()
        else:
            self.abort()

    # -- internals --------------------------------------------------------------------

    def _check_inside(self, target: Path) -> None:
        if self.root is not None:
            problem = link_problem(self.root, target)
            if problem:
                raise UserError(f"{target}: refused: {problem}")

    def _mkdirs(self, folder: Path) -> None:
        missing = []
        d = folder
        try:
            while not d.exists():
                missing.append(d)
                d = d.parent
        except OSError as exc:
            raise UserError(f"{_short(d)}: cannot create output folder: {exc.strerror}") from None
        for d in reversed(missing):
            try:
                d.mkdir()
            except FileExistsError:
                continue
            except OSError as exc:
                raise UserError(f"{_short(d)}: cannot create output folder: {exc.strerror}") from None
            self._created.append(d)

    def _finish_files(self) -> None:
        """Check, fsync and give the output mode to every staged file (a write error surfaces here at the latest)."""
        mode = _file_mode()
        for target, tmp in self._staged.items():
            try:
                fd = os.open(tmp, os.O_RDONLY | os.O_NOFOLLOW)
            except FileNotFoundError:
                raise UserError(f"{target}: was never written (a bug)") from None
            except OSError:  # ELOOP: a link was put in its place
                raise UserError(f"{tmp}: the staged file was replaced by a link (not committed)") from None
            try:
                _plain_file(fd, tmp)
                os.fchmod(fd, mode)
                os.fsync(fd)
            except OSError as exc:
                raise write_error(target, exc) from None
            finally:
                os.close(fd)

    def _sync_folders(self) -> None:
        for d in {t.parent for t in self._staged}:
            try:
                fd = os.open(d, os.O_RDONLY)
                try:
                    os.fsync(fd)
                finally:
                    os.close(fd)
            except OSError:
                pass  # not every filesystem syncs folders


def atomic_write_bytes(path: Path, data: bytes, force: bool = True) -> Path:
    """Write one file transactionally (checked, staged, fsynced, renamed); return its path."""
    with Outputs(force=force) as out:
        out.write_bytes(Path(path), data)
    return Path(path)


def atomic_write_text(path: Path, text: str, force: bool = True) -> Path:
    return atomic_write_bytes(path, text.encode("utf-8"), force)


def atomic_write_json(path: Path, obj: object, force: bool = True) -> Path:
    return atomic_write_text(path, json.dumps(obj, indent=2, allow_nan=False) + "\n", force)
