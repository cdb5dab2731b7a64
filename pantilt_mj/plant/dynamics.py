"""Analytic pan-tilt model of eq (5)-(6), Property 4 and eq (16), (18).

Pure numpy, no MuJoCo. All functions are vectorised over a leading batch
axis: ``q`` and ``qd`` have shape ``(..., 2)``; matrices come back with shape
``(..., 2, 2)``. SI units throughout.

D11's constant term: eq (6) prints ``m2 l2²``; a thin tilt rod pivoted at
radius l1 has ``m2 l1²`` there (docs/paper-readings.md, eq 6). This model, like the
MJCF body it must match, uses the physical ``m2 l1²``. C, G as printed.
The rod's tiny inertia about its own axis, ``rod_axial_inertia`` (needed by
MuJoCo, which rejects a degenerate inertia), adds ``I_a sin² q2`` to D11; it
is included so that the model matches the MJCF exactly.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np

from ..trajectory import Trajectory

__all__ = ["PlantParams", "inertia", "bias", "gravity", "friction", "regressor", "theta", "alpha_bounds"]

GRAVITY = 9.81


def _vec2(x: object) -> tuple[float, float]:
    a = np.asarray(x, dtype=float).reshape(-1)
    if a.shape != (2,):
        raise ValueError(f"expected 2 values, got {a.shape[0]}")
    return (float(a[0]), float(a[1]))


@dataclass(frozen=True)
class PlantParams:
    """Physical parameters of the pan-tilt (defaults: models/README.md).

    m1, m2 [kg], l1, l2 [m]; J motor inertia [kg·m²]; Fs static (dry)
    friction [N·m]; Fv viscous friction [N·m·s/rad]; rod_axial_inertia [kg·m²].
    """

    m1: float = 43.5
    m2: float = 0.62
    l1: float = 0.3
    l2: float = 0.6
    J: tuple[float, float] = (2.7, 1.5)
    Fs: tuple[float, float] = (3.1, 0.4)
    Fv: tuple[float, float] = (0.31, 0.04)
    rod_axial_inertia: float = 1e-6
    g: float = GRAVITY

    def __post_init__(self) -> None:
        for name in ("J", "Fs", "Fv"):
            object.__setattr__(self, name, _vec2(getattr(self, name)))
        for f in fields(self):
            v = np.asarray(getattr(self, f.name), dtype=float)
            if not np.all(np.isfinite(v)):
                raise ValueError(f"{f.name}: must be finite, got {getattr(self, f.name)}")
            if f.name in ("m1", "m2", "l1", "l2", "rod_axial_inertia") and np.any(v <= 0):
                raise ValueError(f"{f.name}: must be positive, got {getattr(self, f.name)}")
            if np.any(v < 0):
                raise ValueError(f"{f.name}: must be non-negative, got {getattr(self, f.name)}")

    def with_(self, **changes: object) -> "PlantParams":
        """A copy with some fields replaced."""
        return replace(self, **changes)

    @property
    def Phi(self) -> np.ndarray:
        """True Φ = [J1, J2, Fs1, Fs2] of Property 4, shape (4,)."""
        return np.array([*self.J, *self.Fs])

    def as_dict(self) -> dict[str, object]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


def _coefficients(p: PlantParams) -> tuple[float, float, float, float]:
    """D11 = a + b cos q2 + c cos² q2 (without J), and D22."""
    ia = p.rod_axial_inertia
    d22 = p.m2 * p.l2**2 / 3.0
    a = 0.5 * p.m1 * p.l1**2 + p.m2 * p.l1**2 + ia  # eq (6), our reading (docs/paper-readings.md)
    b = p.m2 * p.l1 * p.l2
    c = d22 - ia
    return a, b, c, d22


def inertia(p: PlantParams, q: np.ndarray, with_motor: bool = True) -> np.ndarray:
    """M(q) = D(q) + J (eq 5-6), shape (..., 2, 2). ``with_motor=False`` gives D(q)."""
    q = np.asarray(q, dtype=float)
    a, b, c, d22 = _coefficients(p)
    c2 = np.cos(q[..., 1])
    out = np.zeros(q.shape[:-1] + (2, 2))
    out[..., 0, 0] = a + b * c2 + c * c2**2
    out[..., 1, 1] = d22
    if with_motor:
        out[..., 0, 0] += p.J[0]
        out[..., 1, 1] += p.J[1]
    return out


def coriolis(p: PlantParams, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """C(q, q̇) of eq (6), shape (..., 2, 2)."""
    q = np.asarray(q, dtype=float)
    qd = np.asarray(qd, dtype=float)
    _, b, c, _ = _coefficients(p)
    s2, s22 = np.sin(q[..., 1]), np.sin(2 * q[..., 1])
    out = np.zeros(q.shape[:-1] + (2, 2))
    out[..., 0, 0] = -b * qd[..., 1] * s2
    out[..., 0, 1] = -c * qd[..., 0] * s22
    out[..., 1, 0] = qd[..., 0] * (0.5 * b * s2 + 0.5 * c * s22)
    return out


def gravity(p: PlantParams, q: np.ndarray) -> np.ndarray:
    """G(q) = [0, ½ m2 g l2 cos q2] (eq 5), shape (..., 2)."""
    q = np.asarray(q, dtype=float)
    out = np.zeros(q.shape)
    out[..., 1] = 0.5 * p.m2 * p.g * p.l2 * np.cos(q[..., 1])
    return out


def bias(p: PlantParams, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """C(q, q̇) q̇ + G(q), shape (..., 2): MuJoCo's ``qfrc_bias``."""
    C = coriolis(p, q, qd)
    return np.einsum("...ij,...j->...i", C, np.asarray(qd, dtype=float)) + gravity(p, q)


def friction(p: PlantParams, qd: np.ndarray) -> np.ndarray:
    """F_v q̇ + F_s sgn(q̇) (eq 5), shape (..., 2)."""
    qd = np.asarray(qd, dtype=float)
    return np.asarray(p.Fv) * qd + np.asarray(p.Fs) * np.sign(qd)


def inverse_dynamics(p: PlantParams, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
    """τ of eq (5) for a given motion, shape (..., 2)."""
    M = inertia(p, q)
    return np.einsum("...ij,...j->...i", M, np.asarray(qdd, dtype=float)) + bias(p, q, qd) + friction(p, qd)


def regressor(qd: np.ndarray, qdd: np.ndarray | None) -> np.ndarray:
    """W of Property 4 (eq 10, docs/paper-readings.md), shape (..., n, 2n).

    ``W = [diag(q̈) diag(sgn q̇)]`` so that ``W Φ = J q̈ + F_s sgn(q̇)`` with
    ``Φ = [J1..Jn, Fs1..Fsn]``. ``qdd=None`` gives the no-AFB regressor
    ``diag(sgn q̇)`` of shape (..., n, n).
    """
    qd = np.asarray(qd, dtype=float)
    n = qd.shape[-1]
    eye = np.eye(n)
    sgn = np.sign(qd)[..., None, :] * eye
    if qdd is None:
        return sgn
    acc = np.asarray(qdd, dtype=float)[..., None, :] * eye
    return np.concatenate([acc, sgn], axis=-1)


def theta(p: PlantParams, q_d: np.ndarray, qd_d: np.ndarray, qdd_d: np.ndarray) -> np.ndarray:
    """ϑ = D(q_d) q̈_d + C(q_d, q̇_d) q̇_d + G(q_d) + F_v q̇_d (eq 16, docs/paper-readings.md), shape (..., 2)."""
    D = inertia(p, q_d, with_motor=False)
    return (
        np.einsum("...ij,...j->...i", D, np.asarray(qdd_d, dtype=float))
        + bias(p, q_d, qd_d)
        + np.asarray(p.Fv) * np.asarray(qd_d, dtype=float)
    )


def alpha_bounds(
    p: PlantParams,
    trajectory: Trajectory,
    margin: float = 1.5,
    include_motor_inertia: bool = False,
    samples: int = 4096,
    t0: float | None = None,
) -> np.ndarray:
    """The bounding constants α of eq (18), shape (n,).

    α_i = margin · max_t |ϑ_i(t)| over one period of the desired trajectory,
    sampled from ``t0`` (default: 4 periods in, past any start-up transient).
    ``include_motor_inertia=True`` bounds ``ϑ + J q̈_d`` instead: the no-AFB
    reading leaves the motor-inertia term to the learning feedforward
    (docs/paper-readings.md, Tables 1-2), so its saturation must admit it.
    The default margin 1.5 leaves room for the learning term to carry what the
    adaptive term has not yet learned.
    """
    if margin < 1.0:
        raise ValueError(f"margin: must be at least 1, got {margin}")
    T = trajectory.period
    start = 4 * T if t0 is None else t0
    t = start + np.linspace(0.0, T, samples, endpoint=False)
    s = trajectory.sample(t)
    th = theta(p, s.q, s.qd, s.qdd)
    if include_motor_inertia:
        th = th + np.asarray(p.J) * s.qdd
    return margin * np.max(np.abs(th), axis=0)
