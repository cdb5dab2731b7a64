"""Metrics computed from a run's record, after the run (never inside the tick).

Errors are the TRUE tracking errors ``q_d − q`` (MuJoCo's link angle), not
what the controller saw. Per axis: the paper's Table 1-2 criteria (worst-case
|e| and RMS e in degrees, RMS τ in N·m) over the whole run and over the last
full period, RMS e per period (the learning curve), the final adaptive
estimates against the plant's true J and Fs, the RMS error of every estimate
against truth, and the fraction of ticks in torque saturation.

Where the torque goes: ``chatter_tau`` is the RMS of the recorded τ with its
spectrum at and below ``CHATTER_CUTOFF_HZ`` removed (an ideal high-pass by
FFT over the whole run, mean removed): the eq (42) trajectory's own torque
lies below it but for the friction's sign steps (about 0.46 N·m pan,
0.06 N·m tilt above 3 Hz on the default plant). ``tau_peak_hz`` is the
frequency of the largest spectral line of τ above the cutoff (the chatter's
frequency). ``J_hat_min``/``J_hat_max`` bound Ĵ over the run (``J_hat`` is the
final value), ``rms_tau_per_period`` is RMS τ per full period. Ĵ and F̂s are the
controller's signals ``J_hat`` and ``Fs_hat`` read by name (None for a controller
that does not record them).

``signals`` (:func:`signal_metrics`): every signal the controller declares, by its
name: unit, meaning and per axis the final value, minimum, maximum and RMS.
"""

from __future__ import annotations

import math

import numpy as np

from ..plant.model import JOINTS
from .record import Record

__all__ = ["compute_metrics", "window_metrics", "signal_metrics", "CHATTER_CUTOFF_HZ", "torque_spectrum"]

# Hz: the torque content above it is chatter (eq 42's fundamental is 1/(2π) ≈ 0.16 Hz; its
# torque is smooth but for friction's sign steps).
CHATTER_CUTOFF_HZ = 3.0


def _rms(x: np.ndarray) -> np.ndarray:
    return np.sqrt(np.mean(np.square(x), axis=0)) if len(x) else np.full(x.shape[1:], np.nan)


def _f(x: float) -> float | None:
    """JSON-friendly float (None for NaN)."""
    x = float(x)
    return None if math.isnan(x) else x


def torque_spectrum(tau: np.ndarray, dt: float, cutoff_hz: float = CHATTER_CUTOFF_HZ) -> tuple[np.ndarray, np.ndarray]:
    """Per column of ``tau`` (ticks, n): (RMS above ``cutoff_hz``, frequency of the largest line above it, Hz)."""
    n = tau.shape[1]
    if len(tau) < 4:
        return np.full(n, np.nan), np.full(n, np.nan)
    x = np.fft.rfft(tau - tau.mean(axis=0), axis=0)
    f = np.fft.rfftfreq(len(tau), dt)
    x[f <= cutoff_hz] = 0.0
    high = np.fft.irfft(x, n=len(tau), axis=0)
    above = f > cutoff_hz
    if not np.any(above):
        return np.full(n, np.nan), np.full(n, np.nan)
    peak = f[above][np.argmax(np.abs(x[above]), axis=0)]
    return _rms(high), peak


def compute_metrics(
    record: Record,
    period: float,
    J_true: np.ndarray,
    Fs_true: np.ndarray,
    torque_limit: np.ndarray,
) -> dict[str, object]:
    """Metrics of ``record`` by axis name. ``period``: the trajectory's T (s)."""
    t = record.t
    e = np.degrees(record["q_des"] - record["q"])
    tau = record["tau"]
    dt = float(t[1] - t[0]) if len(t) > 1 else float("nan")
    per = int(round(period / dt)) if len(t) > 1 else 0
    full = len(t) // per if per else 0
    last = slice((full - 1) * per, full * per) if full else slice(0, 0)
    est_err = {
        "q_rad": _rms(record["q_hat"] - record["q"]),
        "qd_rad_s": _rms(record["qd_hat"] - record["qd"]),
        "qdd_rad_s2": _rms(record["qdd_hat"] - record["qdd"]),
    }
    sat = np.mean(np.abs(tau) >= torque_limit * (1 - 1e-12), axis=0) if len(t) else np.zeros(len(JOINTS))
    chatter, peak_hz = torque_spectrum(tau, dt)
    J_run, Fs_run = record.get("J_hat"), record.get("Fs_hat")
    axes: dict[str, object] = {}
    for j, name in enumerate(JOINTS):
        J_hat = J_run[-1, j] if len(t) else np.nan
        Fs_hat = Fs_run[-1, j] if len(t) else np.nan
        axes[name] = {
            "worst_e_deg": _f(np.max(np.abs(e[:, j]))) if len(t) else None,
            "rms_e_deg": _f(_rms(e[:, j])),
            "rms_tau": _f(_rms(tau[:, j])),
            "last_period": {
                "worst_e_deg": _f(np.max(np.abs(e[last, j]))) if full else None,
                "rms_e_deg": _f(_rms(e[last, j])) if full else None,
                "rms_tau": _f(_rms(tau[last, j])) if full else None,
            },
            "rms_e_deg_per_period": [_f(_rms(e[i * per:(i + 1) * per, j])) for i in range(full)],
            "rms_tau_per_period": [_f(_rms(tau[i * per:(i + 1) * per, j])) for i in range(full)],
            "chatter_tau": _f(chatter[j]),
            "tau_peak_hz": _f(peak_hz[j]),
            "J_hat": _f(J_hat),
            "J_hat_min": _f(np.min(J_run[:, j])) if len(t) else None,
            "J_hat_max": _f(np.max(J_run[:, j])) if len(t) else None,
            "J_true": float(J_true[j]),
            "Fs_hat": _f(Fs_hat),
            "Fs_true": float(Fs_true[j]),
            "Fs_rel_err": _f(abs(Fs_hat - Fs_true[j]) / Fs_true[j]) if Fs_true[j] > 0 else None,
            "J_rel_err": _f(abs(J_hat - J_true[j]) / J_true[j]) if J_true[j] > 0 else None,
            "estimate_rms_err": {k: _f(v[j]) for k, v in est_err.items()},
            "saturation_fraction": _f(sat[j]),
        }
    return {"ticks": int(record.size), "t_end": _f(t[-1]) if len(t) else 0.0, "periods": full,
            "chatter_cutoff_hz": CHATTER_CUTOFF_HZ, "axes": axes}


def signal_metrics(record: Record) -> dict[str, object]:
    """metrics.json's ``signals``: per declared signal of the controller, its unit and meaning and per axis
    ``final``, ``min``, ``max`` and ``rms`` over the run (None where not finite)."""
    out: dict[str, object] = {}
    n = len(record.t)
    for s in record.signals:
        x = record[s.name]
        axes = {}
        for j, name in enumerate(JOINTS):
            v = x[:, j]
            fin = v[np.isfinite(v)]
            axes[name] = {"final": _f(v[-1]) if n else None,
                          "min": _f(np.min(fin)) if len(fin) else None,
                          "max": _f(np.max(fin)) if len(fin) else None,
                          "rms": _f(_rms(fin)) if len(fin) else None}
        out[s.name] = {"unit": s.unit, "meaning": s.meaning, "axes": axes}
    return out


def window_metrics(record: Record, t_from: float) -> dict[str, object]:
    """The Table 1-2 criteria over the ticks at or after ``t_from`` (s): a scenario's stress window."""
    t = record.t
    sel = t >= t_from - 1e-9
    e = np.degrees(record["q_des"] - record["q"])[sel]
    tau = record["tau"][sel]
    axes = {}
    for j, name in enumerate(JOINTS):
        axes[name] = {
            "worst_e_deg": _f(np.max(np.abs(e[:, j]))) if len(e) else None,
            "rms_e_deg": _f(_rms(e[:, j])) if len(e) else None,
            "rms_tau": _f(_rms(tau[:, j])) if len(e) else None,
        }
    return {"t_from": float(t_from), "ticks": int(sel.sum()), "axes": axes}
