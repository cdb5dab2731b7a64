"""Controllers users bring: loaded by path, built once per run, their failures named as failures.

``controller.kind = "module:Name"`` (or ``"package.module:Name"``) names a class. Where the module's file
sits in the scenario file's folder (``module.py``, or ``package/`` with ``__init__.py``), it is loaded from
that file under a module name unique to the file's resolved path and content (:func:`load_module`), so two
scenarios with a same-named ``ctrl.py`` in different folders each get their own, and an edited file is
loaded afresh; otherwise the module is imported by name from the installed packages. Every user source a
module loads (its file, and the scenario-folder modules it imports) is hashed (:attr:`UserLaw.sources`) so
sweeps record the code they ran.

Two forms (docs/controllers.md):

* a Python object (:class:`UserController`): ``step(k, est, des[, io])`` is called from Python once per
  tick, between the compiled sensing and actuation halves, on the Python engine (:class:`UserLaw`);
* a compiled step (:class:`CompiledController`): ``compiled_step`` is a numba function with a fixed
  signature over preallocated arrays; the tick kernel calls it through a C entry point, on either engine,
  with no Python per tick (:mod:`pantilt_mj.control.compiled`).

An exception in a Python ``step``, or a τ of the wrong shape, ends the run ``failed`` (not ``diverged``):
one line naming the exception, the traceback kept (:attr:`UserLaw.traceback`) for the run's ``error.txt``.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import inspect
import sys
import traceback
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any, Protocol, runtime_checkable

import numpy as np

from ..errors import UserError
from ..plant.dynamics import PlantParams
from .baselines import B_ROWS
from .compiled import CompiledLaw, is_compiled
from .hybrid import G_TAUMAX, TorqueLimited
from .signals import Signal, signals_from

__all__ = ["ControllerContext", "TickInputs", "UserController", "CompiledController", "UserLaw", "KIND_USER",
           "load_module", "load_user_controller", "module_sources", "find_user_module", "user_controller_unimported",
           "user_class"]

KIND_USER = -1  # a user's Python controller: the Python engine calls it between the tick's halves

_PREFIX = "pantilt_mj_user_"


@dataclass(frozen=True)
class ControllerContext:
    """What a user's controller is built from (once per run).

    n joints; dt the control period (s); tau_max (n,) the actuator limits at the start of the run (N·m; the
    limits of each tick, events included, are :attr:`TickInputs.tau_max`); nominal: the model the controller
    may believe, a :class:`~pantilt_mj.plant.dynamics.PlantParams` (its fields, names and units:
    docs/controllers.md); period: the trajectory's T (s); params: the scenario's ``[controller.params]``
    table, as given; counts_per_rev: the encoder's resolution at the start of the run.
    """

    n: int
    dt: float
    tau_max: np.ndarray
    nominal: PlantParams
    period: float
    params: dict[str, Any]
    counts_per_rev: float = 16384.0


@dataclass(frozen=True)
class TickInputs:
    """What a Python step is told at each tick besides the estimates and the desired motion.

    Read-only (n,) arrays, valid during the call only: ``tau_max`` the torque limits now (N·m; a
    torque-limit event's new limits from the tick it takes effect); ``encoder_counts`` the encoder's reading
    in counts (noise, glitches, latency and dropouts included) and ``encoder_angle`` the same reading as an
    angle (rad, counts · 2π / cpr at the current resolution): what the observer is fed.
    """

    tau_max: np.ndarray
    encoder_counts: np.ndarray
    encoder_angle: np.ndarray


@runtime_checkable
class UserController(Protocol):
    """A controller users bring: ``Name(ctx: ControllerContext)``.

    ``reads_acceleration``: whether ``step`` reads q̂̈ (est[2]). ``reset()``: back to the initial state (called
    at every run's start). ``step(k, est, des)`` or ``step(k, est, des, io)`` → τ, shape (n,), N·m, before
    saturation; est and des are (3, n) arrays (q, q̇, q̈ estimated; q_d, q̇_d, q̈_d), io a
    :class:`TickInputs`, all read-only views valid during the call only.

    Optional ``signals``: what it records, a sequence of (name, unit, meaning) (names: identifiers, not a
    record field such as ``q`` or ``tau``); its ``step`` then returns ``(τ, values)``, values of shape
    (len(signals), n), row i the i-th signal. They appear in the record, metrics.json (``signals``),
    compare.json and the recording under their names.
    """

    reads_acceleration: bool

    def reset(self) -> None: ...

    def step(self, k: int, est: np.ndarray, des: np.ndarray) -> np.ndarray: ...


class CompiledController(Protocol):
    """A controller whose step is compiled: ``Name(ctx: ControllerContext)`` with

    ``reads_acceleration: bool``; ``params``: a 1-d float64 array (the step's constants, read-only to it);
    ``state``: a 1-d float64 array, the step's initial state (copied at every run's start; the step updates
    its copy in place); ``compiled_step``: a ``numba.njit`` function
    ``(k, est, des, tau_max, enc, params, state, sig, tau) -> None`` over int64 k and C-ordered float64
    arrays est (3, n), des (3, n), tau_max (n,) the limits now (N·m), enc (2, n) the encoder's counts and
    angle (rad), params, state, and the outputs sig (len(signals), n) (the declared ``signals``, as a Python
    controller's) and τ (n,) N·m before saturation (:mod:`pantilt_mj.control.compiled`).
    """

    reads_acceleration: bool
    params: np.ndarray
    state: np.ndarray


def _read_only(a: np.ndarray) -> np.ndarray:
    v = a.view()
    v.flags.writeable = False
    return v


def _arity(fn: object) -> int:
    """Positional parameters of a bound method (self excluded); 3 when it cannot be told."""
    try:
        params = inspect.signature(fn).parameters.values()
    except (TypeError, ValueError):
        return 3
    if any(p.kind is p.VAR_POSITIONAL for p in params):
        return 4
    return sum(p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD) for p in params)


class UserLaw(TorqueLimited):
    """A user's Python controller in the law's layout: the loop calls :meth:`step` between the tick's halves.

    ``sources``: {resolved path: sha256} of the user code the controller's module loaded.
    ``traceback``: the last failed step's traceback ('' while none failed).
    """

    kind = KIND_USER

    def __init__(self, impl: UserController, n: int, tau_max: np.ndarray, sources: dict[str, str],
                 signals: tuple[Signal, ...] = ()) -> None:
        self.impl, self.n, self.sources = impl, n, sources
        self.reads_acceleration = bool(getattr(impl, "reads_acceleration", True))
        self.signals = signals
        self.sig = np.full((len(signals), n), np.nan)
        g = np.zeros((B_ROWS, n))
        g[G_TAUMAX] = tau_max
        self.gains = g
        self.scal = np.zeros(1)
        self.int_e = np.zeros(n)
        self.mem = np.zeros((1, n))
        self.phi = np.full(2 * n, np.nan)
        self.out = np.zeros((4, n))
        self._counts, self._angle = np.zeros(n), np.zeros(n)
        self.io = TickInputs(_read_only(g[G_TAUMAX]), _read_only(self._counts), _read_only(self._angle))
        self._with_io = _arity(impl.step) >= 4
        self.traceback, self._reset_fault = "", ""

    def reset(self) -> None:
        """The user's reset; one that raises (or exits) is the run's first tick's controller fault."""
        self.traceback, self._reset_fault = "", ""
        try:
            self.impl.reset()
        except (Exception, SystemExit) as exc:  # noqa: BLE001 - a user's bug ends the run, not the process
            self.traceback = traceback.format_exc()
            self._reset_fault = f"reset() raised {type(exc).__name__}: {exc}".splitlines()[0]

    def step(self, k: int, est: np.ndarray, des: np.ndarray) -> tuple[str, bool]:
        """Fill ``out`` for tick k from the estimates ``est`` (5, n: q̂, q̂̇, q̂̈, then the encoder's counts and
        angle, as the tick writes them) and the desired motion ``des`` (3, n); returns ('', False), or the
        one-line reason the run ends and whether it is the controller's failure (an exception, a wrong shape)
        rather than a diverging loop. The user's step sees est's rows 0-2."""
        if self._reset_fault:
            return f"controller fault at tick {k}: {self._reset_fault}", True
        self._counts[:] = est[3]
        self._angle[:] = est[4]
        est = est[:3]
        try:
            got = self.impl.step(k, est, des, self.io) if self._with_io else self.impl.step(k, est, des)
            if self.signals:
                if not (isinstance(got, tuple) and len(got) == 2):
                    return self._fault(k, "step must return (tau, signal values), it declares signals")
                got, values = got
                values = np.asarray(values, dtype=float)
                if values.shape != self.sig.shape:
                    return self._fault(k, f"step returned signal values of shape {values.shape}, "
                                          f"expected {self.sig.shape}")
                self.sig[:] = values
            tau = np.asarray(got, dtype=float)
        except (Exception, SystemExit) as exc:  # noqa: BLE001 - a user's bug (sys.exit too) ends the run, not the process
            self.traceback = traceback.format_exc()
            return f"controller fault at tick {k}: {type(exc).__name__}: {exc}".splitlines()[0], True
        if tau.shape != (self.n,):
            return self._fault(k, f"step returned shape {tau.shape}, expected ({self.n},)")
        if not np.all(np.isfinite(tau)):
            return f"controller fault at tick {k}: step returned a non-finite torque {tau.tolist()}", False
        lim = self.gains[G_TAUMAX]
        self.out[0] = des[0] - est[0]
        self.out[1] = des[1] - est[1]
        self.out[2] = np.clip(tau, -lim, lim)
        self.out[3] = tau
        return "", False

    def _fault(self, k: int, what: str) -> tuple[str, bool]:
        """A step that broke its contract (a shape, a missing value): the run fails, the reason is its error."""
        reason = f"controller fault at tick {k}: {what}"
        self.traceback = reason + "\n"
        return reason, True


# -- loading by path ------------------------------------------------------------------------------------------


def _module_file(mod_name: str, folder: Path) -> tuple[Path, Path] | None:
    """(file, top) of ``mod_name`` inside ``folder``: ``a/b.py`` or ``a/b/__init__.py``; top: the file of its
    top-level module or package (``a.py`` or ``a/__init__.py``); None when it is not there."""
    parts = mod_name.split(".")
    base = folder.joinpath(*parts)
    for f in (base.with_suffix(".py"), base / "__init__.py"):
        if f.is_file():
            top = folder / parts[0]
            return f.resolve(), (top / "__init__.py" if len(parts) > 1 or f.name == "__init__.py"
                                 else top.with_suffix(".py")).resolve()
    return None


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _own_files(file: Path, top: Path) -> list[Path]:
    """A user module's own sources, sorted: its file, its top-level module's, and every ``.py`` of the
    top-level package when it is one (what its name and a sweep's manifest hash, without importing it)."""
    files = {f for f in (file, top) if f.is_file()}  # a namespace package has no top file
    if top.name == "__init__.py":
        files.update(p.resolve() for p in top.parent.rglob("*.py") if "__pycache__" not in p.parts)
    return sorted(files)


def _unique_name(file: Path, top: Path) -> str:
    """A module name unique to the top module's resolved path and the content of its own files."""
    h = hashlib.sha256(str(top).encode())
    for f in _own_files(file, top):
        h.update(f.as_posix().encode())
        h.update(f.read_bytes())
    stem = top.parent.name if top.name == "__init__.py" else top.stem
    return f"{_PREFIX}{h.hexdigest()[:16]}_{stem}"


def _in(folder: Path, f: str | None) -> bool:
    return f is not None and Path(f).resolve().is_relative_to(folder)


def _installed_roots() -> list[Path]:
    """Where installed packages and the standard library live (site-packages, the prefix's lib)."""
    import site
    import sysconfig

    roots = {sysconfig.get_paths()[k] for k in ("stdlib", "platstdlib", "purelib", "platlib")}
    roots.update(site.getsitepackages() if hasattr(site, "getsitepackages") else [])
    roots.add(site.getusersitepackages())
    return [Path(r).resolve() for r in roots if r]


def _users_folder(mod_name: str) -> Path | None:
    """The folder on ``sys.path`` that holds ``mod_name``'s top module when that is a user's file (not an
    installed package, not the standard library), found without importing it: a user file is then one module
    whichever way it is reached (beside a scenario, on ``PYTHONPATH``, by ``module:Name``), one name and one
    numba cache entry per file and content."""
    top = mod_name.split(".")[0]
    if top in sys.modules and not top.startswith(_PREFIX):
        return None  # already imported under its plain name (by the user's own code): that module it is
    try:
        spec = importlib.util.find_spec(top)
    except (ImportError, ValueError):
        return None
    origin = getattr(spec, "origin", None) if spec is not None else None
    if not origin or not origin.endswith(".py"):
        return None
    path = Path(origin).resolve()
    if any(path.is_relative_to(r) for r in _installed_roots()):
        return None
    return path.parent.parent if path.name == "__init__.py" else path.parent


def load_module(mod_name: str, folder: Path | None) -> tuple[ModuleType, dict[str, str]]:
    """The module ``mod_name``, from ``folder`` when its file is there (under a name unique to its path and
    content), else installed; and {resolved path: sha256} of every source in ``folder`` it loaded.

    ImportError when the module is found nowhere; any exception of the module's own code propagates.
    """
    found = _module_file(mod_name, folder) if folder is not None else None
    if found is None:
        folder = _users_folder(mod_name)  # on sys.path (PYTHONPATH, the working folder), not an installed package
        found = _module_file(mod_name, folder) if folder is not None else None
    if found is None:
        module = importlib.import_module(mod_name)
        return module, {}
    file, top = found
    top_name = _unique_name(file, top)
    name = ".".join([top_name, *mod_name.split(".")[1:]])
    if name in sys.modules:
        module = sys.modules[name]
        return module, dict(getattr(sys.modules[top_name], "__pantilt_sources__", {}))
    before = set(sys.modules)
    added = str(folder) not in sys.path
    if added:
        sys.path.insert(0, str(folder))  # the module may import its neighbours by name
    try:
        if top_name not in sys.modules:
            pkg = top.name == "__init__.py"
            spec = importlib.util.spec_from_file_location(
                top_name, top, submodule_search_locations=[str(top.parent)] if pkg else None)
            top_mod = importlib.util.module_from_spec(spec)
            sys.modules[top_name] = top_mod
            try:
                spec.loader.exec_module(top_mod)
            except BaseException:
                del sys.modules[top_name]
                raise
        module = importlib.import_module(name) if name != top_name else sys.modules[top_name]
    finally:
        if added:
            sys.path.remove(str(folder))
    files = {file, top}
    files.update(Path(getattr(sys.modules[m], "__file__", None) or file).resolve()
                 for m in set(sys.modules) - before if _in(folder, getattr(sys.modules[m], "__file__", None)))
    sources = {str(f): _digest(f) for f in sorted(files)}
    sys.modules[top_name].__pantilt_sources__ = sources
    return module, dict(sources)


def module_sources(spec: str, folder: Path | None) -> dict[str, str]:
    """{resolved path: sha256} of the user sources ``controller.kind = spec`` loads from ``folder`` (the
    module is loaded, as a run would); {} for a module that is not in ``folder``."""
    _module, sources = load_module(spec.partition(":")[0], folder)
    return sources


def user_class(spec: str, search: Path | None, key: str = "controller.kind") -> tuple[type, ModuleType, dict[str, str]]:
    """The class ``"package.module:Name"`` names, its module and the module's user sources (:func:`load_module`);
    ``search``: the scenario's folder, looked in first; ``key``: the scenario key that set the kind."""
    mod_name, _, cls_name = spec.partition(":")
    if not mod_name or not cls_name.isidentifier():
        raise UserError(f"{key}: a user controller is 'package.module:Name', got {spec!r}")
    try:
        module, sources = load_module(mod_name, search)
    except ImportError as exc:
        where = f" (looked in {search} and the installed packages)" if search else ""
        raise UserError(f"{key}: cannot import {mod_name!r}{where}: {exc}") from None
    except Exception as exc:  # noqa: BLE001 - the user's module fails while importing: its reason, one line
        msg = f"{type(exc).__name__}: {exc}".splitlines()[0]
        raise UserError(f"{key}: importing {mod_name!r} failed: {msg}") from None
    cls = getattr(module, cls_name, None)
    if cls is None:
        raise UserError(f"{key}: module {mod_name!r} has no {cls_name!r}")
    return cls, module, sources


def load_user_controller(spec: str, ctx: ControllerContext, search: Path | None,
                         key: str = "controller.kind") -> "UserLaw | Any":
    """``"package.module:Name"`` → the built controller (a :class:`UserLaw`, or a compiled one); ``search``:
    the scenario's folder, looked in first; ``key``: the scenario key that set the kind (named in errors)."""
    cls, module, sources = user_class(spec, search, key)
    try:  # the user's constructor and the attributes read of it here (a property may raise, or exit)
        impl = cls(ctx)
        signals = signals_from(getattr(impl, "signals", ()), ("t",), f"{key}: {spec}.signals")
        compiled = is_compiled(impl)
        if not compiled and not isinstance(impl, UserController):
            raise UserError(f"{key}: {spec} must have reads_acceleration, reset() and step(k, est, des), "
                            "or reads_acceleration, params, state and compiled_step")
        law = None if compiled else UserLaw(impl, ctx.n, ctx.tau_max, sources, signals)
    except UserError:
        raise
    except (Exception, SystemExit) as exc:  # noqa: BLE001 - the user's code: its reason, one line
        msg = f"{type(exc).__name__}: {exc}".splitlines()[0]
        raise UserError(f"{key}: {spec} could not be built: {msg}") from None
    return CompiledLaw(impl, ctx.n, ctx.tau_max, sources, module, f"{key}: {spec}", signals) if compiled else law


class _NotImported:
    """A stand-in for a user's controller that was found but not imported (``validate`` without ``--import``):
    zero torque, so everything else of the loop can be built and checked."""

    reads_acceleration = False

    def __init__(self, n: int) -> None:
        self.n = n

    def reset(self) -> None:
        pass

    def step(self, k: int, est: np.ndarray, des: np.ndarray) -> np.ndarray:
        return np.zeros(self.n)


def find_user_module(spec: str, search: Path | None, key: str = "controller.kind") -> Path:
    """The file that ``"package.module:Name"`` would load, found without importing (running) anything.

    Looks in ``search`` (the scenario's folder) first, as :func:`load_module` does, then on ``sys.path``,
    the way the import system's path finder does; a package's ``__init__.py`` is located, not run. One-line
    UserError when not found."""
    from importlib.machinery import PathFinder

    mod_name, _, cls_name = spec.partition(":")
    if not mod_name or not cls_name.isidentifier() or not all(p.isidentifier() for p in mod_name.split(".")):
        raise UserError(f"{key}: a user controller is 'package.module:Name', got {spec!r}")
    if search is not None and (found_here := _module_file(mod_name, search)) is not None:
        return found_here[0]
    locations: list[str] | None = [p for p in sys.path if p]
    found = None
    for part in mod_name.split("."):
        found = PathFinder.find_spec(part, locations) if locations is not None else None
        if found is None:
            break
        locations = list(found.submodule_search_locations or []) or None
    if found is None:
        if mod_name in sys.builtin_module_names:
            raise UserError(f"{key}: {mod_name!r} is a built-in module, not a controller's file")
        where = f" (looked in {search} and the installed packages)" if search else ""
        raise UserError(f"{key}: no module {mod_name!r}{where}; nothing was imported")
    origin = found.origin or next(iter(found.submodule_search_locations or []), "")
    return Path(origin)


def user_controller_unimported(spec: str, ctx: ControllerContext, search: Path | None,
                               key: str = "controller.kind") -> UserLaw:
    """``spec`` located (:func:`find_user_module`) but not imported: a zero-torque stand-in in its place, whose
    ``sources`` hash the module's own files in ``search`` without running them (its file and its top-level
    module's; every file of a package), as a sweep's manifest records them before any worker imports."""
    find_user_module(spec, search, key)
    found = _module_file(spec.partition(":")[0], search) if search is not None else None
    files = _own_files(*found) if found is not None else []
    return UserLaw(_NotImported(ctx.n), ctx.n, ctx.tau_max, {str(f): _digest(f) for f in files})
