"""The controller interface: which controller a variant runs, built from its typed config.

A controller is an object with the hybrid law's array layout (``gains``,
``scal``, ``int_e``, ``mem``, ``phi``, ``out``; ``reset()``), an integer
``kind``, and the signals it records: ``signals`` (a tuple of
:class:`~pantilt_mj.control.signals.Signal`, name, unit, meaning) and ``sig``
(shape (len(signals), n), filled every tick). The loop's one compiled tick
dispatches on ``kind`` (:func:`control_step`), so the compiled engine runs
every built-in kind from the same cached callback, with no Python in the tick;
the record gets one column block per declared signal, under its name.

Built-in kinds (:data:`KINDS`): ``hybrid`` (the paper's law,
:mod:`pantilt_mj.control.hybrid`), ``repetitive`` (the same kernel, learning term
only), and the textbook baselines of :mod:`pantilt_mj.control.baselines`. Each
declares whether it reads the acceleration estimate q̂̈ and the signals it records.

A user's controller is ``controller.kind = "package.module:Name"``
(:class:`UserController`, docs/controllers.md): a class built from a
:class:`ControllerContext`; its ``step`` is called once per tick from
Python, between the compiled sensing and actuation halves of the tick, on the
Python engine. It records the signals its ``signals`` attribute declares (the
values: ``step`` returns them beside τ). A step that raises, or returns τ of
the wrong shape or not finite, ends the run ``diverged`` with a one-line reason.
"""

from __future__ import annotations

import importlib
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numba
import numpy as np

from .baselines import (B_GAMMA1, B_JN, B_KA, B_KD, B_KI, B_KP, B_ROWS, B_TQ, B_UPS_F, B_UPS_J, KIND_ADAPTIVE,
                        KIND_ADAPTIVE_FULL, SIGNALS as BASELINE_SIGNALS, full_phi0,
                        KIND_AFB, KIND_CT, KIND_DOB, KIND_PD, KIND_PID, baseline_step, nominal_scalars)
from ..plant.dynamics import PlantParams, inertia
from ..errors import UserError
from .hybrid import G_TAUMAX, SIGNALS as HYBRID_SIGNALS, TorqueLimited, law_step
from .signals import Signal, signals_from

__all__ = ["KINDS", "KindInfo", "control_step", "BaselineLaw", "ControllerContext", "UserController",
           "load_user_controller", "find_user_module", "user_controller_unimported", "KIND_HYBRID", "KIND_USER",
           "baseline_gains", "kind_keys"]

KIND_HYBRID = 0
KIND_USER = -1  # a user's controller: the Python engine calls it between the tick's halves


@dataclass(frozen=True)
class KindInfo:
    """A built-in kind: its dispatch id, whether it reads q̂̈, the signals it records, its own keys."""

    kind: int
    reads_acceleration: bool
    signals: tuple[Signal, ...]
    keys: tuple[str, ...]

    @property
    def signal(self) -> str:
        """Deprecated (metrics' ``theta_hat_signal``, one release): the meaning of the kind's first signal."""
        return self.signals[0].meaning if self.signals else "unused (NaN)"


_PD_KEYS = ("Kp", "Kd", "model_scale", "gravity_compensation")
_B = BASELINE_SIGNALS
KINDS: dict[str, KindInfo] = {
    "hybrid": KindInfo(KIND_HYBRID, True, HYBRID_SIGNALS, ()),
    "repetitive": KindInfo(KIND_HYBRID, False, HYBRID_SIGNALS, ()),
    "pd": KindInfo(KIND_PD, False, _B["pd"], _PD_KEYS),
    "pid": KindInfo(KIND_PID, False, _B["pid"], ("Kp", "Kd", "Ki")),
    "computed_torque": KindInfo(KIND_CT, False, _B["computed_torque"], ("Kp", "Kd", "model_scale")),
    "adaptive": KindInfo(KIND_ADAPTIVE, False, _B["adaptive"],
                         ("Kd", "model_scale", "gravity_compensation", "adaptive_regressor")),
    "dob": KindInfo(KIND_DOB, True, _B["dob"], ("Kp", "Kd", "model_scale", "dob_time_constant")),
    "afb_classic": KindInfo(KIND_AFB, True, _B["afb_classic"], _PD_KEYS + ("Ka",)),
}


# the hybrid law's keys; the rule keys set every baseline's default gains (baseline_gains)
_HYBRID_KEYS = ("Gamma1", "Gamma2", "Lambda", "K1", "K2", "Upsilon", "kappa", "delta0", "delta1", "regressor",
                "anti_windup", "phi0", "acc_in_delta", "adaptation_regressor", "no_afb_feedforward", "q_filter_hz",
                "memory_leak", "phi_min", "phi_max", "alpha", "alpha_margin", "period")
_REPETITIVE_KEYS = ("Gamma1", "Gamma2", "Lambda", "K1", "kappa", "delta0", "delta1", "anti_windup", "q_filter_hz",
                    "memory_leak", "alpha", "alpha_margin", "period")
_RULE_KEYS = ("Gamma1", "Gamma2", "Lambda", "kappa", "delta0")


def kind_keys(kind: str) -> set[str]:
    """The ``[controller]`` keys that ``kind`` reads (besides ``kind``); any other key set for it is an error."""
    if kind == "hybrid":
        return set(_HYBRID_KEYS)
    if kind == "repetitive":
        return set(_REPETITIVE_KEYS)
    if kind in KINDS:
        extra = ("Upsilon",) if kind == "adaptive" else ()
        return set(KINDS[kind].keys + _RULE_KEYS + extra)
    return {"params", "model_scale", "period"}


@numba.njit(cache=True)
def control_step(kind: int, k: int, est: np.ndarray, des: np.ndarray, gains: np.ndarray, scal: np.ndarray,
                 int_e: np.ndarray, mem: np.ndarray, phi: np.ndarray, out: np.ndarray, sig: np.ndarray) -> None:
    """One tick of the built-in controller ``kind`` (arrays as :func:`pantilt_mj.control.hybrid.law_step`)."""
    if kind == KIND_HYBRID:
        law_step(k, est, des, gains, scal, int_e, mem, phi, out, sig)
    else:
        baseline_step(kind, k, est, des, gains, scal, int_e, mem, phi, out, sig)


def baseline_gains(Gamma1: np.ndarray, Gamma2: np.ndarray, Lambda: np.ndarray, kappa: float,
                   delta0: float) -> dict[str, np.ndarray]:
    """The baselines' default gains: the hybrid law's linear feedback at ‖Z‖ = 0 (docs/controllers.md).

    The hybrid law applies (Λ + κδ0²) r_h with r_h = ė + Γ1 e + Γ2 ∫e (eq 14, 21), so Kd = Λ + κδ0²
    [N·m·s/rad], Kp = Kd Γ1 [N·m/rad], Ki = Kd Γ2 [N·m/(rad·s)].
    """
    kd = np.asarray(Lambda, dtype=float) + kappa * delta0**2
    return {"Kd": kd, "Kp": kd * np.asarray(Gamma1, dtype=float), "Ki": kd * np.asarray(Gamma2, dtype=float)}


@dataclass
class BaselineLaw(TorqueLimited):
    """A built-in baseline with its state, for n joints at control period ``dt`` (s).

    ``gains``: per-joint gains by row (pantilt_mj.control.baselines B_*), each (n,) in SI units; ``nominal``: the model
    the controller believes; ``tau_max`` (n,) N·m.
    """

    name: str
    n: int
    dt: float
    nominal: PlantParams
    tau_max: np.ndarray
    Kp: np.ndarray
    Kd: np.ndarray
    Ki: np.ndarray
    Ka: np.ndarray
    Gamma1: np.ndarray
    Upsilon: np.ndarray
    dob_time_constant: float
    gravity_compensation: bool = True
    adaptive_regressor: str = "property4"
    kind: int = field(init=False)
    reads_acceleration: bool = field(init=False)

    def __post_init__(self) -> None:
        info = KINDS[self.name]
        self.kind, self.reads_acceleration = info.kind, info.reads_acceleration
        n = self.n
        g = np.zeros((B_ROWS, n))
        for row, name in ((B_KP, "Kp"), (B_KD, "Kd"), (B_KI, "Ki"), (B_KA, "Ka")):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != (n,) or not np.all(np.isfinite(v)) or np.any(v < 0):
                raise UserError(f"controller.{name}: must be {n} finite non-negative numbers, got {v.tolist()!r}")
            g[row] = v
        if self.name in ("pd", "pid", "computed_torque", "afb_classic", "dob") and np.any(g[B_KD] <= 0):
            raise UserError(f"controller.Kd: must be positive, got {g[B_KD].tolist()!r}")
        # the nominal inertia seen by each joint at q = 0 (kg·m²): DOB, AFB and the CT outer loop
        g[B_JN] = np.diag(inertia(self.nominal, np.zeros(2)))
        g[G_TAUMAX] = self.tau_max
        g[B_GAMMA1] = self.Gamma1
        g[B_UPS_J], g[B_UPS_F] = self.Upsilon[:n], self.Upsilon[n:]
        if not (self.dob_time_constant > 0):
            raise UserError(f"controller.dob_time_constant: must be positive, got {self.dob_time_constant!r}")
        g[B_TQ] = self.dob_time_constant
        self.gains = g
        self.scal = nominal_scalars(self.nominal, self.dt, self.gravity_compensation)
        self.int_e = np.zeros(n)
        self.mem = np.zeros((2, n))
        adaptive = self.kind == KIND_ADAPTIVE
        if adaptive and self.adaptive_regressor == "full":  # Φ̂(0): the nominal model's parameters
            self.kind = KIND_ADAPTIVE_FULL
            self._phi0 = full_phi0(self.nominal)
        else:  # Property 4: Φ̂(0) = 0, as the hybrid law's phi0
            self._phi0 = np.zeros(2 * n) if adaptive else np.full(2 * n, np.nan)
        self.phi = self._phi0.copy()
        self.out = np.zeros((4, n))
        self.signals = info.signals
        self.sig = np.full((len(self.signals), n), np.nan)

    def reset(self) -> None:
        """Zero the integral and the observer/work memory; Φ̂ back to its initial value."""
        self.int_e[:] = 0.0
        self.mem[:] = 0.0
        self.phi[:] = self._phi0

    def update(self, k: int, est: np.ndarray, des: np.ndarray) -> np.ndarray:
        """One tick (Python entry, for tests and tools); returns the (4, n) outputs (``sig``: the signals)."""
        control_step(self.kind, k, np.ascontiguousarray(est, dtype=float), np.ascontiguousarray(des, dtype=float),
                     self.gains, self.scal, self.int_e, self.mem, self.phi, self.out, self.sig)
        return self.out


# -- controllers users bring ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class ControllerContext:
    """What a user's controller is built from.

    n joints; dt the control period (s); tau_max (n,) the actuator limits (N·m, the loop saturates anyway);
    nominal: the plant model the controller may believe (scaled by ``controller.model_scale``); period: the
    trajectory's T (s); params: the scenario's ``[controller.params]`` table, as given.
    """

    n: int
    dt: float
    tau_max: np.ndarray
    nominal: PlantParams
    period: float
    params: dict[str, Any]


@runtime_checkable
class UserController(Protocol):
    """A controller users bring: ``Name(ctx: ControllerContext)``.

    ``reads_acceleration``: whether ``step`` reads q̂̈ (est[2]). ``reset()``: back to the initial state (called
    at every run's start). ``step(k, est, des)`` → τ, shape (n,), N·m, before saturation; est and des are
    (3, n) arrays (q, q̇, q̈ estimated; q_d, q̇_d, q̈_d), read-only views valid during the call only. A step may
    be a numba-compiled function underneath (examples/custom_controller.py).

    Optional ``signals``: what it records, a sequence of (name, unit, meaning) (names: identifiers, not a
    record field such as ``q`` or ``tau``); its ``step`` then returns ``(τ, values)``, values of shape
    (len(signals), n), row i the i-th signal. They appear in the record, metrics.json (``signals``),
    compare.json and the recording under their names.
    """

    reads_acceleration: bool

    def reset(self) -> None: ...

    def step(self, k: int, est: np.ndarray, des: np.ndarray) -> np.ndarray: ...


class UserLaw(TorqueLimited):
    """A user's controller in the law's layout: the loop calls :meth:`step` between the tick's halves."""

    kind = KIND_USER

    def __init__(self, impl: UserController, n: int, tau_max: np.ndarray, signals: tuple[Signal, ...] = ()) -> None:
        self.impl, self.n = impl, n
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

    def reset(self) -> None:
        self.impl.reset()

    def step(self, k: int, est: np.ndarray, des: np.ndarray) -> str:
        """Fill ``out`` for tick k; returns '' or the one-line reason the controller failed."""
        try:
            got = self.impl.step(k, est, des)
            if self.signals:
                if not (isinstance(got, tuple) and len(got) == 2):
                    return f"controller fault at tick {k}: step must return (tau, signal values), it declares signals"
                got, values = got
                values = np.asarray(values, dtype=float)
                if values.shape != self.sig.shape:
                    return (f"controller fault at tick {k}: step returned signal values of shape {values.shape}, "
                            f"expected {self.sig.shape}")
                self.sig[:] = values
            tau = np.asarray(got, dtype=float)
        except Exception as exc:  # noqa: BLE001 - a user's bug ends the run, not the process
            return f"controller fault at tick {k}: {type(exc).__name__}: {exc}".splitlines()[0]
        if tau.shape != (self.n,):
            return f"controller fault at tick {k}: step returned shape {tau.shape}, expected ({self.n},)"
        if not np.all(np.isfinite(tau)):
            return f"controller fault at tick {k}: step returned a non-finite torque {tau.tolist()}"
        lim = self.gains[G_TAUMAX]
        self.out[0] = des[0] - est[0]
        self.out[1] = des[1] - est[1]
        self.out[2] = np.clip(tau, -lim, lim)
        self.out[3] = tau
        return ""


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


def find_user_module(spec: str, search: Path | None) -> Path:
    """The file that ``"package.module:Name"`` would import, found without importing (running) anything.

    Looks in ``search`` (the scenario's folder) first, then on ``sys.path``, the way the import system's
    path finder does; a package's ``__init__.py`` is located, not run. One-line UserError when not found."""
    from importlib.machinery import PathFinder

    mod_name, _, cls_name = spec.partition(":")
    if not mod_name or not cls_name.isidentifier() or not all(p.isidentifier() for p in mod_name.split(".")):
        raise UserError(f"controller.kind: a user controller is 'package.module:Name', got {spec!r}")
    locations: list[str] | None = ([str(search)] if search is not None else []) + [p for p in sys.path if p]
    found = None
    for part in mod_name.split("."):
        found = PathFinder.find_spec(part, locations) if locations is not None else None
        if found is None:
            break
        locations = list(found.submodule_search_locations or []) or None
    if found is None:
        if mod_name in sys.builtin_module_names:
            raise UserError(f"controller.kind: {mod_name!r} is a built-in module, not a controller's file")
        where = f" (looked in {search} and the installed packages)" if search else ""
        raise UserError(f"controller.kind: no module {mod_name!r}{where}; nothing was imported")
    origin = found.origin or next(iter(found.submodule_search_locations or []), "")
    return Path(origin)


def load_user_controller(spec: str, ctx: ControllerContext, search: Path | None) -> UserLaw:
    """``"package.module:Name"`` → the built controller; ``search``: a folder tried first (the scenario's)."""
    mod_name, _, cls_name = spec.partition(":")
    if not mod_name or not cls_name.isidentifier():
        raise UserError(f"controller.kind: a user controller is 'package.module:Name', got {spec!r}")
    added = search is not None and str(search) not in sys.path
    if added:
        sys.path.insert(0, str(search))
    try:
        module = importlib.import_module(mod_name)
    except ImportError as exc:
        where = f" (looked in {search} and the installed packages)" if search else ""
        raise UserError(f"controller.kind: cannot import {mod_name!r}{where}: {exc}") from None
    except Exception as exc:  # noqa: BLE001 - the user's module fails while importing: its reason, one line
        raise UserError(f"controller.kind: importing {mod_name!r} failed: {type(exc).__name__}: {exc}") from None
    finally:
        if added:
            sys.path.remove(str(search))
    cls = getattr(module, cls_name, None)
    if cls is None:
        raise UserError(f"controller.kind: module {mod_name!r} has no {cls_name!r}")
    try:
        impl = cls(ctx)
    except UserError:
        raise
    except Exception as exc:  # noqa: BLE001 - the user's constructor: its reason, one line
        raise UserError(f"controller.kind: {spec} could not be built: {type(exc).__name__}: {exc}") from None
    if not isinstance(impl, UserController):
        raise UserError(f"controller.kind: {spec} must have reads_acceleration, reset() and step(k, est, des)")
    signals = signals_from(getattr(impl, "signals", ()), ("t",), f"controller.kind: {spec}.signals")
    return UserLaw(impl, ctx.n, ctx.tau_max, signals)


def user_controller_unimported(spec: str, ctx: ControllerContext, search: Path | None) -> UserLaw:
    """``spec`` located (:func:`find_user_module`) but not imported: a zero-torque stand-in in its place."""
    find_user_module(spec, search)
    return UserLaw(_NotImported(ctx.n), ctx.n, ctx.tau_max)
