"""Velocity and acceleration estimators: the cascaded high-gain observer of eq (1)-(4)
and the finite-difference baselines it is compared with.

Cascaded HGO (paper §2, read as in docs/paper-readings.md: the second line of eq (1) and
(3) is a derivative), per joint::

    d/dt x̂o1 = x̂o2 + L1 (y1 − x̂o1)        eq (1), L1 = β1/ε1, L2 = β2/ε1²  eq (2)
    d/dt x̂o2 =       L2 (y1 − x̂o1)
    d/dt ẑo1 = ẑo2 + L3 (y2 − ẑo1)        eq (3), L3 = β3/ε2, L4 = β4/ε2²  eq (4)
    d/dt ẑo2 =       L4 (y2 − ẑo1)        with y2 = x̂o2

One 4-state linear system per joint, state ``[x̂o1, x̂o2, ẑo1, ẑo2]``, input y1
(the encoder reading). It is discretised exactly for a zero-order-held y1 over
the control period dt (matrix exponential, once at construction), so the
discrete observer is the continuous one sampled, with no Euler error and no
stability limit on ε/dt.

Outputs (rows of the ``(3, n)`` result): position x̂o1 (rad), velocity ẑo1
(rad/s) and acceleration ẑo2 (rad/s²).

Timing convention: ``update(y_k)`` advances the state from t_k to t_k + dt with
y_k held and returns that state; the zero-order hold lags a smooth signal by
dt/2, so relative to the true signal at t_k the returned estimates are dt/2
*ahead* before the observer's own lag, which is (β1/β2)ε1 for velocity and
(β1/β2)ε1 + (β3/β4)ε2 for acceleration (the position filters
(L s + L')/(s² + L s + L') have no first-order lag).

Default gains (see docs/sensing.md for the measurements)
--------------------------------------------------------
β1 = β3 = √2, β2 = β4 = 1: each observer's poles at (−1 ± j)/(√2 ε), damping
1/√2. Why: since L1² = 2 L2, the velocity response L2 s/(s² + L1 s + L2) has
|H/s| = 1/√(1 + (ωε)⁴) ≤ 1 (maximally flat), so the acceleration estimate never
amplifies any frequency of the true acceleration (|H_acc(jω)/(jω)²| ≤ 1, which
keeps a Ĵ q̈̂ feedback with Ĵ below the true inertia inside a small-gain bound);
and for a given lag it is less noisy than critical damping (β1 = 2): the lag
is (β1/β2)ε while the white-noise velocity variance is Δ²/12 · dt · β2²/(2 β1 ε³).

ε trades lag against quantization noise: the velocity lag error is
≈ (β1/β2)·ε1·q̈ while its noise grows like ε1^-1.5, and the acceleration noise
like ε^-2.5. For the default encoder (16384 counts/rev, Δ = 3.83e-4 rad) at
dt = 1 ms on eq (42), the estimator report
(:func:`pantilt_mj.sensing.estimators.estimator_report`) was swept over ε1 ∈ 3..6 ms,
ε2 ∈ 6..15 ms and both dampings. The acceleration error keeps falling with ε2
(noise) until the lag dominates; capping the acceleration lag near 30 ms
(bandwidth 1/ε2 ≈ 67 rad/s, well above the ≤ 5 rad/s content of eq (42))
gives ε2 = 15 ms, and ε1 = 5 ms then keeps the velocity lag at 6.6 ms with
velocity noise ≈ 2.4e-3 rad/s. Result on eq (42): acceleration RMS error
≈ 0.11 rad/s² (≈ 0.3 N·m through Ĵ ≈ 2.7 kg·m², against a 40 N·m limit),
velocity RMS error ≈ 0.009 rad/s. Both ε's are several sampling periods.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, Sequence, Union

import numpy as np
import scipy.linalg
from numba import njit

from ..errors import UserError

__all__ = [
    "ObserverConfig",
    "Estimator",
    "CascadedHGO",
    "HighGainObserver",
    "BackwardDifference",
    "FilteredDifference",
    "chgo_step",
    "hgo_step",
    "backdiff_step",
    "filtdiff_step",
    "chgo_continuous",
    "hgo_continuous",
    "zoh_discretise",
]

Gain = Union[float, Sequence[float]]


# ----------------------------------------------------------------------------
# Kernels (numba, no allocation, arrays and scalars only)
# ----------------------------------------------------------------------------


@njit(cache=True)
def chgo_step(Ad: np.ndarray, Bd: np.ndarray, x: np.ndarray, y: np.ndarray, out: np.ndarray) -> None:
    """One control tick of the cascaded HGO of eq (1)-(4), every joint.

    Parameters
    ----------
    Ad : f8[n, 4, 4]
        Per-joint discrete state matrix (exact ZOH of eq (1)-(4)).
    Bd : f8[n, 4]
        Per-joint discrete input vector.
    x : f8[n, 4]
        State ``[x̂o1 (rad), x̂o2 (rad/s), ẑo1 (rad/s), ẑo2 (rad/s²)]``, updated in place.
    y : f8[n]
        Encoder reading y1 (rad), held over the tick.
    out : f8[3, n]
        Written: position x̂o1 (rad), velocity ẑo1 (rad/s), acceleration ẑo2 (rad/s²).
    """
    n = y.shape[0]
    for i in range(n):
        x0 = x[i, 0]
        x1 = x[i, 1]
        x2 = x[i, 2]
        x3 = x[i, 3]
        u = y[i]
        for r in range(4):
            # x[k+1] = Ad x[k] + Bd y1[k]: exact ZOH solution of eq (1)-(4)
            x[i, r] = Ad[i, r, 0] * x0 + Ad[i, r, 1] * x1 + Ad[i, r, 2] * x2 + Ad[i, r, 3] * x3 + Bd[i, r] * u
        out[0, i] = x[i, 0]
        out[1, i] = x[i, 2]
        out[2, i] = x[i, 3]


@njit(cache=True)
def hgo_step(Ad: np.ndarray, Bd: np.ndarray, x: np.ndarray, y: np.ndarray, out: np.ndarray) -> None:
    """One tick of the single HGO of eq (1)-(2): position and velocity only.

    ``Ad`` f8[n, 2, 2], ``Bd`` f8[n, 2], state ``x`` f8[n, 2] = [x̂o1 (rad),
    x̂o2 (rad/s)], ``y`` f8[n] (rad); ``out`` f8[3, n] rows x̂o1, x̂o2, NaN
    (no acceleration estimate).
    """
    n = y.shape[0]
    for i in range(n):
        x0 = x[i, 0]
        x1 = x[i, 1]
        u = y[i]
        x[i, 0] = Ad[i, 0, 0] * x0 + Ad[i, 0, 1] * x1 + Bd[i, 0] * u  # eq (1), exact ZOH
        x[i, 1] = Ad[i, 1, 0] * x0 + Ad[i, 1, 1] * x1 + Bd[i, 1] * u
        out[0, i] = x[i, 0]
        out[1, i] = x[i, 1]
        out[2, i] = np.nan


@njit(cache=True)
def backdiff_step(inv_dt: float, s: np.ndarray, y: np.ndarray, out: np.ndarray) -> None:
    """Backward-difference velocity and double-difference acceleration.

    ``inv_dt`` 1/dt (1/s); state ``s`` f8[2, n] = [previous y (rad), previous
    velocity (rad/s)]; ``out`` f8[3, n] rows y, (y_k − y_{k−1})/dt,
    (y_k − 2 y_{k−1} + y_{k−2})/dt².
    """
    n = y.shape[0]
    for i in range(n):
        v = (y[i] - s[0, i]) * inv_dt
        a = (v - s[1, i]) * inv_dt
        s[0, i] = y[i]
        s[1, i] = v
        out[0, i] = y[i]
        out[1, i] = v
        out[2, i] = a


@njit(cache=True)
def filtdiff_step(inv_dt: float, alpha: float, s: np.ndarray, y: np.ndarray, out: np.ndarray) -> None:
    """First-order-filtered differences.

    velocity = LPF(backward difference of y), acceleration = LPF(backward
    difference of the filtered velocity); LPF is 1/(τ s + 1) discretised with
    ``alpha = 1 − exp(−dt/τ)``. State ``s`` f8[3, n] = [previous y (rad),
    filtered velocity (rad/s), filtered acceleration (rad/s²)]; ``out`` f8[3, n]
    rows y, velocity, acceleration.
    """
    n = y.shape[0]
    for i in range(n):
        v_raw = (y[i] - s[0, i]) * inv_dt
        v = s[1, i] + alpha * (v_raw - s[1, i])
        a_raw = (v - s[1, i]) * inv_dt
        a = s[2, i] + alpha * (a_raw - s[2, i])
        s[0, i] = y[i]
        s[1, i] = v
        s[2, i] = a
        out[0, i] = y[i]
        out[1, i] = v
        out[2, i] = a


# ----------------------------------------------------------------------------
# Continuous models and their exact discretisation
# ----------------------------------------------------------------------------


def hgo_continuous(beta1: float, beta2: float, eps: float) -> tuple[np.ndarray, np.ndarray]:
    """Continuous (A f8[2,2], B f8[2]) of one HGO, eq (1)-(2), state [x̂o1, x̂o2]."""
    L1 = beta1 / eps  # eq (2)
    L2 = beta2 / eps**2  # eq (2)
    A = np.array([[-L1, 1.0], [-L2, 0.0]])  # eq (1)
    B = np.array([L1, L2])
    return A, B


def chgo_continuous(
    beta1: float, beta2: float, beta3: float, beta4: float, eps1: float, eps2: float
) -> tuple[np.ndarray, np.ndarray]:
    """Continuous (A f8[4,4], B f8[4]) of the cascade eq (1)-(4), state [x̂o1, x̂o2, ẑo1, ẑo2]."""
    L1, L2 = beta1 / eps1, beta2 / eps1**2  # eq (2)
    L3, L4 = beta3 / eps2, beta4 / eps2**2  # eq (4)
    A = np.array(
        [
            [-L1, 1.0, 0.0, 0.0],  # eq (1), first line
            [-L2, 0.0, 0.0, 0.0],  # eq (1), second line (a derivative)
            [0.0, L3, -L3, 1.0],  # eq (3), y2 = x̂o2
            [0.0, L4, -L4, 0.0],  # eq (3), second line
        ]
    )
    B = np.array([L1, L2, 0.0, 0.0])
    return A, B


def zoh_discretise(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation: ``expm([[A, B], [0, 0]] dt)``."""
    m = A.shape[0]
    M = np.zeros((m + 1, m + 1))
    M[:m, :m] = A * dt
    M[:m, m] = B * dt
    E = scipy.linalg.expm(M)
    return E[:m, :m].copy(), E[:m, m].copy()


# ----------------------------------------------------------------------------
# Configuration
# ----------------------------------------------------------------------------


def _check_number(field: str, v: object) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise UserError(f"observer.{field}: must be a number, got {v!r}")
    f = float(v)
    if not math.isfinite(f):
        raise UserError(f"observer.{field}: must be finite, got {v!r}")
    return f


def _check_gain(field: str, v: Gain, why: str) -> None:
    values = list(v) if isinstance(v, (list, tuple, np.ndarray)) else [v]
    if len(values) == 0:
        raise UserError(f"observer.{field}: must not be empty")
    for x in values:
        if _check_number(field, x) <= 0.0:
            raise UserError(f"observer.{field}: must be positive{why}, got {x!r}")


_HURWITZ = {
    "beta1": " (s² + β1 s + β2 must be Hurwitz)",
    "beta2": " (s² + β1 s + β2 must be Hurwitz)",
    "beta3": " (s² + β3 s + β4 must be Hurwitz)",
    "beta4": " (s² + β3 s + β4 must be Hurwitz)",
    "eps1": "",
    "eps2": "",
}


@dataclass(frozen=True)
class ObserverConfig:
    """Gains of the cascaded HGO, eq (2) and (4).

    Each field is a scalar (same gain on every joint) or a sequence with one
    value per joint. Units: β1, β3 dimensionless; β2, β4 dimensionless; ε1, ε2
    in seconds (1/ε is the observer's bandwidth in rad/s).

    Defaults: β1 = β3 = √2, β2 = β4 = 1 (damping 1/√2, maximally flat
    velocity response) and ε1 = 5 ms, ε2 = 15 ms, chosen for the default
    encoder (16384 counts/rev) at dt = 1 ms by measuring lag against
    quantization noise on eq (42); see the module docstring and docs/sensing.md.
    """

    beta1: Gain = math.sqrt(2.0)
    beta2: Gain = 1.0
    beta3: Gain = math.sqrt(2.0)
    beta4: Gain = 1.0
    eps1: Gain = 0.005
    eps2: Gain = 0.015

    def __post_init__(self) -> None:
        for field, why in _HURWITZ.items():
            _check_gain(field, getattr(self, field), why)

    def per_joint(self, n: int) -> dict[str, np.ndarray]:
        """Each gain broadcast to shape ``(n,)``; a sequence must have length n."""
        result = {}
        for field in _HURWITZ:
            v = np.asarray(getattr(self, field), dtype=float)
            if v.ndim == 0:
                v = np.full(n, float(v))
            elif v.shape != (n,):
                raise UserError(f"observer.{field}: expected one value or {n} (one per joint), got {v.size}")
            result[field] = v
        return result


def _check_dt(dt: object) -> float:
    if isinstance(dt, bool) or not isinstance(dt, (int, float, np.integer, np.floating)):
        raise UserError(f"dt: must be a number, got {dt!r}")
    f = float(dt)
    if not math.isfinite(f) or f <= 0.0:
        raise UserError(f"dt: must be finite and positive, got {dt!r}")
    return f


def _check_n(n: object) -> int:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n <= 0:
        raise UserError(f"n: must be a positive integer, got {n!r}")
    return int(n)


def _check_discrete(Ad: np.ndarray, what: str, dt: float) -> None:
    if not np.all(np.isfinite(Ad)):
        raise UserError(f"observer: discretised {what} is not finite at dt={dt:g} s; check eps and dt")
    rho = max(float(np.max(np.abs(np.linalg.eigvals(a)))) for a in Ad)
    if rho >= 1.0:
        raise UserError(f"observer: discretised {what} is unstable at dt={dt:g} s (spectral radius {rho:.6g} >= 1)")


def _initial(y0: np.ndarray | None, n: int) -> np.ndarray:
    if y0 is None:
        return np.zeros(n)
    y0 = np.asarray(y0, dtype=float)
    if y0.shape != (n,):
        raise ValueError(f"y0: expected shape ({n},), got {y0.shape}")
    if not np.all(np.isfinite(y0)):
        raise ValueError(f"y0: must be finite, got {y0}")
    return y0


def _start_at(x: np.ndarray, out: np.ndarray, y0: np.ndarray) -> None:
    """An observer state at position ``y0`` with every derivative 0, and its outputs."""
    x[:] = 0.0
    x[:, 0] = y0
    out[:] = 0.0
    out[0] = y0


def _as_input(y: np.ndarray, n: int) -> np.ndarray:
    y = np.ascontiguousarray(y, dtype=np.float64)
    if y.shape != (n,):
        raise ValueError(f"y: expected shape ({n},), got {y.shape}")
    return y


# ----------------------------------------------------------------------------
# Estimators
# ----------------------------------------------------------------------------


class Estimator(Protocol):
    """What the estimator report loops over.

    ``update(y)`` takes the encoder reading (rad, shape ``(n,)``) and returns a
    ``(3, n)`` array: position (rad), velocity (rad/s), acceleration (rad/s²;
    NaN rows where the estimator gives none). The array is owned by the
    estimator and overwritten on the next call.
    """

    name: str
    n: int
    dt: float

    def reset(self, y0: np.ndarray | None = None) -> None: ...

    def update(self, y: np.ndarray) -> np.ndarray: ...


class CascadedHGO:
    """The cascaded high-gain observer of eq (1)-(4) for ``n`` joints at period ``dt`` (s).

    Attributes
    ----------
    A, B : f8[n, 4, 4], f8[n, 4]
        Continuous per-joint model (state [x̂o1, x̂o2, ẑo1, ẑo2]).
    Ad, Bd : f8[n, 4, 4], f8[n, 4]
        Exact ZOH discretisation over dt; pass these to :func:`chgo_step`.
    x : f8[n, 4]
        State.
    out : f8[3, n]
        Last estimates: position, velocity, acceleration.
    """

    name = "chgo"

    def __init__(self, config: ObserverConfig | None = None, n: int = 2, dt: float = 1e-3) -> None:
        self.config = config if config is not None else ObserverConfig()
        self.n = _check_n(n)
        self.dt = _check_dt(dt)
        g = self.config.per_joint(self.n)
        self.A = np.zeros((self.n, 4, 4))
        self.B = np.zeros((self.n, 4))
        self.Ad = np.zeros((self.n, 4, 4))
        self.Bd = np.zeros((self.n, 4))
        for i in range(self.n):
            A, B = chgo_continuous(
                g["beta1"][i], g["beta2"][i], g["beta3"][i], g["beta4"][i], g["eps1"][i], g["eps2"][i]
            )
            self.A[i], self.B[i] = A, B
            self.Ad[i], self.Bd[i] = zoh_discretise(A, B, self.dt)
        _check_discrete(self.Ad, "cascaded HGO", self.dt)
        self.x = np.zeros((self.n, 4))
        self.out = np.zeros((3, self.n))
        self.reset()

    def reset(self, y0: np.ndarray | None = None) -> None:
        """Start at the first reading ``y0`` (rad) with zero velocity and acceleration (no peaking)."""
        _start_at(self.x, self.out, _initial(y0, self.n))

    def update(self, y: np.ndarray) -> np.ndarray:
        """Advance one tick with reading ``y`` (rad, ``(n,)``); returns :attr:`out` ``(3, n)``."""
        chgo_step(self.Ad, self.Bd, self.x, _as_input(y, self.n), self.out)
        return self.out


class HighGainObserver:
    """The single HGO of eq (1)-(2) (β1, β2, ε1 of the config): position and velocity.

    Attributes ``Ad`` f8[n, 2, 2], ``Bd`` f8[n, 2], ``x`` f8[n, 2] = [x̂o1, x̂o2],
    ``out`` f8[3, n] (acceleration row NaN).
    """

    name = "hgo"

    def __init__(self, config: ObserverConfig | None = None, n: int = 2, dt: float = 1e-3) -> None:
        self.config = config if config is not None else ObserverConfig()
        self.n = _check_n(n)
        self.dt = _check_dt(dt)
        g = self.config.per_joint(self.n)
        self.Ad = np.zeros((self.n, 2, 2))
        self.Bd = np.zeros((self.n, 2))
        for i in range(self.n):
            A, B = hgo_continuous(g["beta1"][i], g["beta2"][i], g["eps1"][i])
            self.Ad[i], self.Bd[i] = zoh_discretise(A, B, self.dt)
        _check_discrete(self.Ad, "HGO", self.dt)
        self.x = np.zeros((self.n, 2))
        self.out = np.zeros((3, self.n))
        self.reset()

    def reset(self, y0: np.ndarray | None = None) -> None:
        """Start at ``y0`` (rad) with zero velocity."""
        _start_at(self.x, self.out, _initial(y0, self.n))
        self.out[2] = np.nan

    def update(self, y: np.ndarray) -> np.ndarray:
        """Advance one tick with reading ``y`` (rad); returns :attr:`out` ``(3, n)``."""
        hgo_step(self.Ad, self.Bd, self.x, _as_input(y, self.n), self.out)
        return self.out


class BackwardDifference:
    """Backward-difference velocity, double-difference acceleration (baseline)."""

    name = "backdiff"

    def __init__(self, n: int = 2, dt: float = 1e-3) -> None:
        self.n = _check_n(n)
        self.dt = _check_dt(dt)
        self.inv_dt = 1.0 / self.dt
        self.s = np.zeros((2, self.n))
        self.out = np.zeros((3, self.n))
        self.reset()

    def reset(self, y0: np.ndarray | None = None) -> None:
        """Start at ``y0`` (rad) at rest, so the first differences do not spike."""
        y0 = _initial(y0, self.n)
        self.s[0] = y0
        self.s[1] = 0.0
        self.out[:] = 0.0
        self.out[0] = y0

    def update(self, y: np.ndarray) -> np.ndarray:
        """Advance one tick with reading ``y`` (rad); returns :attr:`out` ``(3, n)``."""
        backdiff_step(self.inv_dt, self.s, _as_input(y, self.n), self.out)
        return self.out


class FilteredDifference:
    """First-order-filtered differences (baseline), time constant ``tau`` (s).

    velocity ≈ s/(τ s + 1)·y, acceleration ≈ s²/(τ s + 1)²·y; lags ≈ τ and
    2τ. Default τ = 15 ms: its acceleration lag (≈ 30 ms) is close to
    the default CHGO's (≈ 28 ms), so the two compare at equal lag.
    """

    name = "filtdiff"

    def __init__(self, n: int = 2, dt: float = 1e-3, tau: float = 0.015) -> None:
        self.n = _check_n(n)
        self.dt = _check_dt(dt)
        if isinstance(tau, bool) or not isinstance(tau, (int, float, np.integer, np.floating)) or not (
            math.isfinite(tau) and tau > 0
        ):
            raise UserError(f"filter.tau: must be finite and positive, got {tau!r}")
        self.tau = float(tau)
        self.inv_dt = 1.0 / self.dt
        self.alpha = 1.0 - math.exp(-self.dt / self.tau)  # exact ZOH of 1/(τ s + 1)
        self.s = np.zeros((3, self.n))
        self.out = np.zeros((3, self.n))
        self.reset()

    def reset(self, y0: np.ndarray | None = None) -> None:
        """Start at ``y0`` (rad) at rest."""
        y0 = _initial(y0, self.n)
        self.s[:] = 0.0
        self.s[0] = y0
        self.out[:] = 0.0
        self.out[0] = y0

    def update(self, y: np.ndarray) -> np.ndarray:
        """Advance one tick with reading ``y`` (rad); returns :attr:`out` ``(3, n)``."""
        filtdiff_step(self.inv_dt, self.alpha, self.s, _as_input(y, self.n), self.out)
        return self.out
