"""An independent reference plant: eq (5)-(6) with ideal Coulomb friction.

Shares nothing with MuJoCo but the parameter values: the rigid-body terms are
:mod:`pantilt_mj.plant.dynamics` (pure numpy), the dry friction is the ideal
stick-slip law of eq (5) — ``F_s sgn(q̇)`` while a joint slips, and while it is
stuck whatever torque in ``[−F_s, F_s]`` holds it still — and the motion is
integrated by ``scipy.integrate.solve_ivp`` as a hybrid system:

- *slip* mode of a joint (direction ``s = ±1``): friction ``F_s s``; an event
  ends the mode when ``s q̇`` reaches 0 (a velocity reversal or a stop);
- *stick* mode: ``q̇ = 0`` and ``q̈ = 0`` exactly; the friction is the torque
  that holds the joint (solved from eq 5 with the other joints' motion); an
  event ends the mode when it reaches ``F_s`` in magnitude (breakaway).

At a stop the joint sticks when the holding torque is within ``F_s`` and
otherwise reverses at once. This is Karnopp's model in the limit of a zero
velocity band, with the band kept where a state is *given* rather than
integrated: a window that starts from a recorded velocity below
``v_band`` in magnitude starts stuck (when the holding torque allows), as
Karnopp's model treats any velocity inside its band.

The torque input is piecewise constant (held over each control tick, as the
loop holds ``ctrl``), so each tick is integrated on its own, and no step of
the integrator straddles a torque jump.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp

from .dynamics import PlantParams, bias, inertia

__all__ = ["StickInterval", "ReferenceRun", "simulate", "holding_torque", "V_BAND"]

# Karnopp's stiction velocity band, rad/s: a given velocity below it counts as stuck.
# 1e-4 rad/s is 0.004 encoder counts (16384/rev) per 1 kHz tick: no sensor sees it.
V_BAND = 1e-4
_RTOL, _ATOL = 1e-10, 1e-13
_MAX_SWITCHES = 64  # mode switches within one tick before we call the input pathological


@dataclass(frozen=True)
class StickInterval:
    """One stop of one joint: stuck from ``t_start`` to ``t_end`` (s); equal for a reversal without sticking."""

    joint: int
    t_start: float
    t_end: float

    @property
    def duration(self) -> float:
        return self.t_end - self.t_start


@dataclass
class ReferenceRun:
    """States at the tick times ``t`` (shape (N+1,)): ``q``, ``qd`` (N+1, n); the stops in order.

    ``ts`` (N·S+1,), ``vs`` (N·S+1, n): the velocity sampled S times a tick
    (``samples_per_tick``), to read stops off it as off a sampled simulator.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    ts: np.ndarray
    vs: np.ndarray
    stops: list[StickInterval] = field(default_factory=list)


def _accel(p: PlantParams, q: np.ndarray, qd: np.ndarray, u: np.ndarray, mode: np.ndarray
           ) -> tuple[np.ndarray, np.ndarray]:
    """q̈ (n,) with stuck joints (mode 0) held, and the holding torque (n,) of every joint.

    eq (5): M(q) q̈ + C q̇ + G + F_v q̇ + f = u, with f = F_s mode on slipping
    joints and, on stuck joints, the f that makes q̈ = 0 (the holding torque).
    For a slipping joint the holding torque is the one it *would* need
    with its q̈ = 0 too (what decides sticking at a stop).
    """
    M = inertia(p, q)
    rhs = u - bias(p, q, qd) - np.asarray(p.Fv) * qd
    slip = np.flatnonzero(mode)
    qdd = np.zeros_like(q)
    if len(slip):
        f = np.asarray(p.Fs) * mode
        qdd[slip] = np.linalg.solve(M[slip[:, None], slip], (rhs - f)[slip])
    hold = rhs - M @ qdd
    return qdd, hold


def holding_torque(p: PlantParams, q: np.ndarray, qd: np.ndarray, u: np.ndarray, mode: np.ndarray,
                   joint: int) -> float:
    """The torque that would hold ``joint`` still (N·m), the other joints in their ``mode``."""
    m = mode.copy()
    m[joint] = 0
    return float(_accel(p, q, qd, u, m)[1][joint])


def _initial_mode(p: PlantParams, q: np.ndarray, qd: np.ndarray, u: np.ndarray, v_band: float) -> np.ndarray:
    """Karnopp at a given state: inside the band a joint is stuck unless its holding torque exceeds F_s."""
    mode = np.sign(qd).astype(int)
    inside = np.abs(qd) < v_band
    mode[inside] = 0
    qd[inside] = 0.0
    return _consistent(p, q, qd, u, mode)


def _consistent(p: PlantParams, q: np.ndarray, qd: np.ndarray, u: np.ndarray, mode: np.ndarray) -> np.ndarray:
    """Release stuck joints whose holding torque exceeds F_s, one at a time (the largest excess first)."""
    Fs = np.asarray(p.Fs)
    for _ in range(len(mode)):
        _, hold = _accel(p, q, qd, u, mode)
        excess = np.where(mode == 0, np.abs(hold) - Fs, -np.inf)
        j = int(np.argmax(excess))
        if excess[j] <= 0:
            break
        mode[j] = int(np.sign(hold[j]))
    return mode


def _events(p: PlantParams, u: np.ndarray, mode: np.ndarray) -> list:
    n = len(mode)
    Fs = np.asarray(p.Fs)
    evs = []
    for j in range(n):
        if mode[j] != 0:
            def ev(t: float, y: np.ndarray, j=j, s=mode[j]) -> float:
                return s * y[n + j]  # slip ends when s q̇ reaches 0
        else:
            def ev(t: float, y: np.ndarray, j=j) -> float:
                _, hold = _accel(p, y[:n], y[n:], u, mode)
                return Fs[j] - abs(hold[j])  # stick ends when |holding torque| reaches F_s
        ev.terminal = True
        ev.direction = -1
        evs.append(ev)
    return evs


def simulate(p: PlantParams, q0: np.ndarray, qd0: np.ndarray, tau: np.ndarray, dt: float,
             t0: float = 0.0, v_band: float = V_BAND, samples_per_tick: int = 1) -> ReferenceRun:
    """Integrate eq (5) from ``(q0, qd0)`` at ``t0`` under ``tau`` (N, n) N·m, each row held for ``dt`` s.

    Returns the state at the N+1 tick times and every stop (stick interval,
    or a reversal without sticking as a zero-length interval) that began in
    the run; a stick still going at the end ends at the last tick time.
    """
    tau = np.asarray(tau, dtype=float)
    N, n = tau.shape
    q = np.array(q0, dtype=float)
    qd = np.array(qd0, dtype=float)
    out_q = np.empty((N + 1, n))
    out_qd = np.empty((N + 1, n))
    out_q[0], out_qd[0] = q, qd
    S = int(samples_per_tick)
    vs = np.empty((N * S + 1, n))
    vs[0] = qd
    mode = _initial_mode(p, q, qd, tau[0], v_band) if N else np.sign(qd).astype(int)
    stuck_since = {j: t0 for j in range(n) if mode[j] == 0}
    stops: list[StickInterval] = []
    for k in range(N):
        u = tau[k]
        t, t1 = t0 + k * dt, t0 + (k + 1) * dt
        sub = t0 + (k + np.arange(1, S + 1) / S) * dt  # this tick's sample times
        i_sub = 0
        mode = _consistent(p, q, qd, u, mode)
        for j in [j for j in stuck_since if mode[j] != 0]:  # released by the new torque
            stops.append(StickInterval(j, stuck_since.pop(j), t))
        for _ in range(_MAX_SWITCHES):
            if not mode.any():  # all stuck and consistent: nothing moves, the holding torques stay put
                if S > 1:
                    vs[1 + k * S + i_sub: 1 + (k + 1) * S] = 0.0
                break
            m = mode.copy()

            def f(_t: float, y: np.ndarray, m=m, u=u) -> np.ndarray:
                qdd, _ = _accel(p, y[:n], y[n:], u, m)
                v = np.where(m != 0, y[n:], 0.0)
                return np.concatenate([v, np.where(m != 0, qdd, 0.0)])

            sol = solve_ivp(f, (t, t1), np.concatenate([q, qd]), method="DOP853", rtol=_RTOL, atol=_ATOL,
                            events=_events(p, u, m), dense_output=S > 1)
            if sol.status < 0:
                raise RuntimeError(f"reference plant: solve_ivp failed at t = {t:.6f} s: {sol.message}")
            y = sol.y[:, -1]
            if S > 1:
                upto = S - 1 if sol.status == 0 else int(np.searchsorted(sub, sol.t[-1], side="right"))
                if upto > i_sub:
                    vs[1 + k * S + i_sub: 1 + k * S + upto] = sol.sol(sub[i_sub:upto])[n:].T
                    i_sub = upto
            q, qd = y[:n].copy(), y[n:].copy()
            t = float(sol.t[-1])
            if sol.status == 0:
                break
            j = next(i for i, te in enumerate(sol.t_events) if len(te))
            if mode[j] != 0:  # a stop: stick, or reverse at once
                qd[j] = 0.0
                h = holding_torque(p, q, qd, u, mode, j)
                if abs(h) <= p.Fs[j]:
                    mode[j] = 0
                    stuck_since[j] = t
                else:
                    mode[j] = int(np.sign(h))
                    stops.append(StickInterval(j, t, t))
            else:  # breakaway
                _, hold = _accel(p, q, qd, u, mode)
                mode[j] = int(np.sign(hold[j]))
                stops.append(StickInterval(j, stuck_since.pop(j), t))
            mode = _consistent(p, q, qd, u, mode)
            for i in [i for i in stuck_since if mode[i] != 0]:
                stops.append(StickInterval(i, stuck_since.pop(i), t))
        else:
            raise RuntimeError(f"reference plant: more than {_MAX_SWITCHES} mode switches in the tick at {t:.6f} s")
        out_q[k + 1], out_qd[k + 1] = q, qd
        vs[(k + 1) * S] = qd
    t_end = t0 + N * dt
    stops.extend(StickInterval(j, s, t_end) for j, s in stuck_since.items())
    stops.sort(key=lambda s: (s.t_start, s.joint))
    ts = t0 + dt * np.arange(N * S + 1) / S
    return ReferenceRun(t=t0 + dt * np.arange(N + 1), q=out_q, qd=out_qd, ts=ts, vs=vs, stops=stops)
