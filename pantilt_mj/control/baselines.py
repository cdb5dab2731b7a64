"""Textbook baseline controllers beside the hybrid law, as compiled kernels over the law's array layout.

Pure numpy + numba, no MuJoCo. Every baseline is one branch of
:func:`baseline_step`, which has the signature of
:func:`pantilt_mj.control.hybrid.law_step` (tick, estimates (3, n), desired (3, n),
gains, scalars, integral, memory, Φ̂, outputs (5, n)), so the loop's one
compiled tick runs any of them (:func:`pantilt_mj.control.base.control_step`).
Outputs: rows e = q_d − q̂, r (the kernel's filtered error, or ė + (Kp/Kd) e),
τ saturated to ±τ_max, τ unsaturated. Each kind records its own signals
(:data:`SIGNALS`), written into its ``sig`` array.

References (docs/controllers.md has the equations and the gain rule):

* ``pd`` — PD with gravity compensation, τ = Kp e + Kd ė + Ĝ(q̂): Takegaki &
  Arimoto, J. Dyn. Sys. Meas. Control 103 (1981); Spong, Hutchinson &
  Vidyasagar, *Robot Modeling and Control* (2006) §8.4.
* ``pid`` — PID, τ = Kp e + Kd ė + Ki ∫e, with conditional integration
  (anti-wind-up): Åström & Hägglund, *Advanced PID Control* (2006) §3.5.
* ``computed_torque`` — τ = M̂(q̂)(q̈_d + K̃d ė + K̃p e) + Ĉ(q̂, q̂̇) q̂̇ + Ĝ(q̂)
  + F̂v q̂̇ + F̂s sgn q̂̇, the nominal model of eq (5)-(6): Spong et al. §8.3;
  Craig, *Introduction to Robotics* (2005) §10.
* ``adaptive`` — Slotine & Li, Int. J. Robotics Research 6(3) (1987): s = ė
  + Γ1 e, q̇_r = q̇_d + Γ1 e, q̈_r = q̈_d + Γ1 ė, τ = Kd s + Y Φ̂ + Ĝ(q̂),
  Φ̂̇ = Υ Yᵀ s with the regressor of Property 4 evaluated at the reference
  motion, Y = [diag(q̈_r) diag(sgn q̇_r)], Φ = [J, Fs].
* ``dob`` — disturbance observer (Ohnishi, Shibata & Murakami, IEEE/ASME
  Trans. Mechatronics 1(1) (1996)): d̂ = Q (τ − J_n q̂̈), Q = 1/(t_Q s + 1),
  τ = J_n q̈_d + Kp e + Kd ė + d̂.
* ``afb_classic`` — PD + gravity compensation + the conventional negative
  acceleration feedback of motion control, τ += K_a (q̈_d − q̂̈) (e.g.
  Studenny & Bélanger, AIAA GNC 1984; Kempf & Kobayashi, IEEE Trans. CST 7(5), 1999).

``repetitive`` is not here: it is the hybrid kernel with its adaptation and
acceleration terms off (:func:`pantilt_mj.control.base.build_controller`).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .hybrid import G_ALPHA, G_TAUMAX, _sat, _sgn
from .signals import Signal

__all__ = ["baseline_step", "B_KP", "B_KD", "B_KI", "B_KA", "B_JN", "B_GAMMA1", "B_UPS_J", "B_UPS_F", "B_ROWS",
           "N_A", "N_B", "N_C", "N_D22", "N_J", "N_FV", "N_FS", "N_GM", "N_LEN", "KIND_PD", "KIND_PID", "KIND_CT",
           "KIND_ADAPTIVE", "KIND_DOB", "KIND_AFB", "KIND_ADAPTIVE_FULL", "P_LEN", "nominal_scalars", "full_phi0",
           "SIGNALS"]

_J_HAT = Signal("J_hat", "kg·m²", "Φ̂'s motor-inertia entry Ĵ (Slotine-Li adaptation)")
_FS_HAT = Signal("Fs_hat", "N·m", "Φ̂'s static-friction entry F̂s (Slotine-Li adaptation)")
#: what each baseline records, by kind name (its ``sig`` rows, in this order)
SIGNALS: dict[str, tuple[Signal, ...]] = {
    "pd": (Signal("G_hat", "N·m", "gravity compensation Ĝ(q̂) (eq 5)"),),
    "pid": (Signal("int_e", "rad·s", "integral of the error ∫e dt (conditionally integrated)"),),
    "computed_torque": (Signal("tau_model", "N·m", "model torque τ − Kp e − Kd ė (eq 5-6, nominal model)"),),
    "adaptive": (_J_HAT, _FS_HAT, Signal("Y_phi", "N·m", "adaptive feedforward Y Φ̂")),
    "dob": (Signal("d_hat", "N·m", "disturbance estimate d̂ acting this tick"),),
    "afb_classic": (Signal("tau_acc", "N·m", "acceleration-feedback term K_a (q̈_d − q̂̈)"),),
}

# Kind ids of the compiled dispatch (0 is the hybrid kernel, pantilt_mj.control.base).
KIND_PD, KIND_PID, KIND_CT, KIND_ADAPTIVE, KIND_DOB, KIND_AFB, KIND_ADAPTIVE_FULL = 1, 2, 3, 4, 5, 6, 7
# Φ̂ of the full eq (6) regressor: [J1, J2, Fs1, Fs2] first (where the record reads Ĵ and F̂s), then the model's
# a, b, c, d22 (kg·m²: D11 = a + b cos q2 + c cos² q2, D22 = d22), gm (N·m: G2 = gm cos q2) and Fv1, Fv2 (N·m·s/rad).
P_A, P_B, P_C, P_D22, P_GM, P_FV = 4, 5, 6, 7, 8, 9
P_LEN = 11

# Rows of a baseline's gain array (shape (B_ROWS, n)); G_ALPHA and G_TAUMAX keep the hybrid law's rows so the
# loop, the events and the metrics read the torque limit where they always do.
B_KP, B_KD, B_KI, B_KA, B_JN = 0, 1, 2, 3, 4
assert G_ALPHA == 5 and G_TAUMAX == 6
B_GAMMA1, B_UPS_J, B_UPS_F, B_TQ = 7, 8, 9, 10
B_ROWS = 11
# Scalars of the nominal model (eq 6 with our reading of D11): D11 = a + b cos q2 + c cos² q2 + J1, D22 = d22 + J2,
# G2 = gm cos q2; then J (n), Fv (n), Fs (n), the control period and the gravity-compensation switch.
N_A, N_B, N_C, N_D22, N_GM, N_DT, N_GRAV = 0, 1, 2, 3, 4, 5, 6
N_J, N_FV, N_FS = 7, 9, 11
N_LEN = 13


def nominal_scalars(p: object, dt: float, gravity_compensation: bool) -> np.ndarray:
    """The scalar array of a baseline from nominal :class:`~pantilt_mj.plant.dynamics.PlantParams` ``p``."""
    from ..plant.dynamics import _coefficients

    a, b, c, d22 = _coefficients(p)
    s = np.zeros(N_LEN)
    s[[N_A, N_B, N_C, N_D22]] = a, b, c, d22
    s[N_GM] = 0.5 * p.m2 * p.g * p.l2  # eq (5): G2 = ½ m2 g l2 cos q2
    s[N_DT] = dt
    s[N_GRAV] = float(gravity_compensation)
    s[N_J:N_J + 2], s[N_FV:N_FV + 2], s[N_FS:N_FS + 2] = p.J, p.Fv, p.Fs
    return s


@numba.njit(cache=True)
def _gravity(scal: np.ndarray, q: np.ndarray, j: int) -> float:
    """Ĝ_j(q) of eq (5), with the gravity-compensation switch."""
    if j != 1 or scal[N_GRAV] == 0.0:
        return 0.0
    return scal[N_GM] * math.cos(q[1])


@numba.njit(cache=True)
def _inverse_dynamics(scal: np.ndarray, q: np.ndarray, qd: np.ndarray, v: np.ndarray, tau: np.ndarray) -> None:
    """τ = M̂(q) v + Ĉ(q, q̇) q̇ + Ĝ(q) + F̂v q̇ + F̂s sgn q̇ (eq 5-6) for the two joints."""
    a, b, c, d22 = scal[N_A], scal[N_B], scal[N_C], scal[N_D22]
    c2, s2, s22 = math.cos(q[1]), math.sin(q[1]), math.sin(2.0 * q[1])
    m11 = a + b * c2 + c * c2 * c2 + scal[N_J]
    m22 = d22 + scal[N_J + 1]
    cq0 = -b * qd[1] * s2 * qd[0] - c * qd[0] * s22 * qd[1]  # eq (6): C row 1 times q̇
    cq1 = qd[0] * (0.5 * b * s2 + 0.5 * c * s22) * qd[0]  # eq (6): C row 2 times q̇
    tau[0] = m11 * v[0] + cq0 + scal[N_FV] * qd[0] + scal[N_FS] * _sgn(qd[0])
    tau[1] = m22 * v[1] + cq1 + scal[N_GM] * c2 + scal[N_FV + 1] * qd[1] + scal[N_FS + 1] * _sgn(qd[1])


@numba.njit(cache=True)
def _reference(est: np.ndarray, des: np.ndarray, gains: np.ndarray, j: int, which: int) -> float:
    """Slotine-Li's s = ė + Γ1 e (which 0), q̇_r = q̇_d + Γ1 e (1) or q̈_r = q̈_d + Γ1 ė (2) of joint j."""
    e = des[0, j] - est[0, j]
    ed = des[1, j] - est[1, j]
    g1 = gains[B_GAMMA1, j]
    if which == 0:
        return ed + g1 * e
    if which == 1:
        return des[1, j] + g1 * e
    return des[2, j] + g1 * ed


def full_phi0(p: object) -> np.ndarray:
    """Φ̂(0) of the full regressor from nominal :class:`~pantilt_mj.plant.dynamics.PlantParams` ``p`` (P_* order)."""
    from ..plant.dynamics import _coefficients

    a, b, c, d22 = _coefficients(p)
    return np.array([*p.J, *p.Fs, a, b, c, d22, 0.5 * p.m2 * p.g * p.l2, *p.Fv])


@numba.njit(cache=True)
def _slotine_li_full(est: np.ndarray, des: np.ndarray, gains: np.ndarray, phi: np.ndarray, out: np.ndarray,
                     sig: np.ndarray, dt: float) -> None:
    """Slotine-Li with the full regressor of eq (5)-(6): τ = Kd s + Y(q̂, q̂̇, q̇_r, q̈_r) Φ̂, Φ̂̇ = Υ Yᵀ s.

    Υ: the law's J entry of each joint for D's a, b, c, d22 (pan's) and J_j, its Fs entry for gm, Fv_j, Fs_j.
    Adaptation is frozen on a tick where a saturated joint's s pushes further into the limit.
    """
    q2, qd1, qd2 = est[0, 1], est[1, 0], est[1, 1]
    c2, s2, s22 = math.cos(q2), math.sin(q2), math.sin(2.0 * q2)
    s = (_reference(est, des, gains, 0, 0), _reference(est, des, gains, 1, 0))  # tuples: nothing on the heap
    vr = (_reference(est, des, gains, 0, 1), _reference(est, des, gains, 1, 1))
    ar = (_reference(est, des, gains, 0, 2), _reference(est, des, gains, 1, 2))
    # eq (6) with our D11: rows of Y over [J1, J2, Fs1, Fs2, a, b, c, d22, gm, Fv1, Fv2]
    y1b = c2 * ar[0] - qd2 * s2 * vr[0]
    y1c = c2 * c2 * ar[0] - qd1 * s22 * vr[1]
    y2b = 0.5 * s2 * qd1 * vr[0]
    y2c = 0.5 * s22 * qd1 * vr[0]
    ff1 = (phi[0] * ar[0] + phi[2] * _sgn(vr[0]) + phi[P_A] * ar[0] + phi[P_B] * y1b + phi[P_C] * y1c
           + phi[P_FV] * vr[0])
    ff2 = (phi[1] * ar[1] + phi[3] * _sgn(vr[1]) + phi[P_B] * y2b + phi[P_C] * y2c + phi[P_D22] * ar[1]
           + phi[P_GM] * c2 + phi[P_FV + 1] * vr[1])
    freeze = False
    for j in range(2):
        tau = gains[B_KD, j] * s[j] + (ff1 if j == 0 else ff2)
        ts = _sat(tau, gains[G_TAUMAX, j])
        freeze = freeze or (tau != ts and s[j] * tau > 0.0)
        out[0, j] = des[0, j] - est[0, j]
        out[1, j] = s[j]
        out[2, j] = ts
        out[3, j] = tau
        sig[2, j] = ff1 if j == 0 else ff2
    if not freeze:
        _adapt_full(gains, phi, dt, s, vr, ar, y1b, y1c, y2b, y2c, c2)
    for j in range(2):
        sig[0, j], sig[1, j] = phi[j], phi[2 + j]  # Ĵ, F̂s after this tick's adaptation


@numba.njit(cache=True)
def _adapt_full(gains: np.ndarray, phi: np.ndarray, dt: float, s: tuple[float, float], vr: tuple[float, float],
                ar: tuple[float, float], y1b: float, y1c: float, y2b: float, y2c: float, c2: float) -> None:
    """Φ̂̇ = Υ Yᵀ s of the full regressor, one Euler step of ``dt`` (P_* order)."""
    uj, uf = gains[B_UPS_J], gains[B_UPS_F]
    phi[0] += dt * uj[0] * ar[0] * s[0]
    phi[1] += dt * uj[1] * ar[1] * s[1]
    phi[2] += dt * uf[0] * _sgn(vr[0]) * s[0]
    phi[3] += dt * uf[1] * _sgn(vr[1]) * s[1]
    phi[P_A] += dt * uj[0] * ar[0] * s[0]
    phi[P_B] += dt * uj[0] * (y1b * s[0] + y2b * s[1])
    phi[P_C] += dt * uj[0] * (y1c * s[0] + y2c * s[1])
    phi[P_D22] += dt * uj[1] * ar[1] * s[1]
    phi[P_GM] += dt * uf[1] * c2 * s[1]
    phi[P_FV] += dt * uf[0] * vr[0] * s[0]
    phi[P_FV + 1] += dt * uf[1] * vr[1] * s[1]


@numba.njit(cache=True)
def baseline_step(kind: int, k: int, est: np.ndarray, des: np.ndarray, gains: np.ndarray, scal: np.ndarray,
                  int_e: np.ndarray, mem: np.ndarray, phi: np.ndarray, out: np.ndarray, sig: np.ndarray) -> float:
    """One tick of the baseline ``kind`` (KIND_*); arrays as :func:`pantilt_mj.control.hybrid.law_step`.

    State: int_e (n,) ∫e dt (pid); mem (2, n) d̂ and the last saturated τ (dob), v and τ_id work rows (CT);
    phi (2n,) Φ̂ = [Ĵ, F̂s] (adaptive). sig: the kind's signals (:data:`SIGNALS` of the kind's name), rows in
    their order. Returns 0.
    """
    n = est.shape[1]
    dt = scal[N_DT]
    if kind == KIND_ADAPTIVE_FULL:
        _slotine_li_full(est, des, gains, phi, out, sig, dt)
        return 0.0
    if kind == KIND_CT:
        for j in range(n):
            e = des[0, j] - est[0, j]
            ed = des[1, j] - est[1, j]
            jn = gains[B_JN, j]  # outer-loop gains in 1/s², 1/s: the PD gains over the nominal inertia
            mem[0, j] = des[2, j] + (gains[B_KD, j] * ed + gains[B_KP, j] * e) / jn
        _inverse_dynamics(scal, est[0], est[1], mem[0], mem[1])
    for j in range(n):
        e = des[0, j] - est[0, j]  # eq (12)
        ed = des[1, j] - est[1, j]
        kp, kd = gains[B_KP, j], gains[B_KD, j]
        lim = gains[G_TAUMAX, j]
        r = ed + (kp / kd) * e if kd > 0.0 else ed
        if kind == KIND_CT:
            tau = mem[1, j]
            sig[0, j] = tau - kp * e - kd * ed
        elif kind == KIND_ADAPTIVE:
            g1 = gains[B_GAMMA1, j]
            r = ed + g1 * e  # s of Slotine-Li
            qr_d = des[1, j] + g1 * e
            qr_dd = des[2, j] + g1 * ed
            ff = phi[j] * qr_dd + phi[n + j] * _sgn(qr_d)  # Y Φ̂, Property 4 at the reference motion
            sig[2, j] = ff
            tau = kd * r + ff + _gravity(scal, est[0], j)
        elif kind == KIND_DOB:
            sig[0, j] = mem[0, j]
            tau = gains[B_JN, j] * des[2, j] + kp * e + kd * ed + mem[0, j]
        else:  # pd, pid, afb_classic
            grav = _gravity(scal, est[0], j)
            tau = kp * e + kd * ed + grav
            if kind == KIND_PID:
                tau += gains[B_KI, j] * (int_e[j] + e * dt)
            elif kind == KIND_AFB:
                acc = gains[B_KA, j] * (des[2, j] - est[2, j])
                sig[0, j] = acc
                tau += acc
            else:
                sig[0, j] = grav
        ts = _sat(tau, lim)
        if kind == KIND_PID:
            if not (tau != ts and e * tau > 0.0):  # conditional integration: no wind-up into the limit
                int_e[j] += e * dt
            sig[0, j] = int_e[j]
        elif kind == KIND_ADAPTIVE:
            if not (tau != ts and r * tau > 0.0):
                phi[j] += dt * gains[B_UPS_J, j] * (des[2, j] + gains[B_GAMMA1, j] * ed) * r  # Φ̂̇ = Υ Yᵀ s
                phi[n + j] += dt * gains[B_UPS_F, j] * _sgn(des[1, j] + gains[B_GAMMA1, j] * e) * r
            sig[0, j], sig[1, j] = phi[j], phi[n + j]
        elif kind == KIND_DOB:
            # d̂ = Q (τ − J_n q̂̈): backward-Euler first-order low-pass, time constant t_Q; τ: the last command
            w = dt / (gains[B_TQ, j] + dt)
            mem[0, j] += w * (mem[1, j] - gains[B_JN, j] * est[2, j] - mem[0, j])
            mem[1, j] = ts
        out[0, j] = e
        out[1, j] = r
        out[2, j] = ts
        out[3, j] = tau
    return 0.0
