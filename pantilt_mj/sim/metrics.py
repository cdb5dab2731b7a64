"""Metrics of a run, accumulated window by window from its record (never inside the tick).

:class:`MetricsStream` is a sink of :class:`pantilt_mj.sim.loop.ClosedLoop`: it takes each window of
the record as the loop fills it and keeps only running sums, so a run's metrics need memory that does
not grow with its length (but for one float per axis and criterion per period, the learning
curve). :func:`compute_metrics` feeds a whole record through it as one window; a window's sums are
numpy's own reductions of today's expressions and windows are added (compensated), so one window gives
the figures the whole-record expressions give to the bit, and many windows the same within
floating-point rounding (``tests/test_long_runs.py``).

Errors are the TRUE tracking errors ``q_d − q`` (MuJoCo's link angle), not
what the controller saw. Per axis: the paper's Table 1-2 criteria (worst-case
|e| and RMS e in degrees, RMS τ in N·m) over the whole run and over the last
full period and the last :data:`LAST_PERIODS` (``last_periods``), RMS e per period (the learning curve),
the final adaptive estimates against the plant's true J and Fs, the RMS error of every estimate
against truth, and the fraction of ticks in torque saturation.

The disturbance's own effect (:class:`DisturbancePair`): a run with
torque-disturbance events is paired with its undisturbed twin (the same
scenario, seed and variant without those events); per axis, ``rms_e_deg`` and
``worst_e_deg`` are the RMS and the largest |e_with − e_without| (degrees) and
``rms_tau`` the RMS of τ_with − τ_without (N·m), over the ticks both ran.

Where the torque goes: ``chatter_tau`` is the RMS of the recorded τ with its
spectrum at and below ``CHATTER_CUTOFF_HZ`` removed (an ideal high-pass by
FFT over the whole run, mean removed): the eq (42) trajectory's own torque
lies below it but for the friction's sign steps (about 0.46 N·m pan,
0.06 N·m tilt above 3 Hz on the default plant). ``tau_peak_hz`` is the
frequency of the largest spectral line of τ above the cutoff (the chatter's
frequency). Runs longer than :data:`CHATTER_EXACT_TICKS` ticks estimate both by Welch's method
instead (segments of :data:`CHATTER_SEGMENT_TICKS` ticks, each mean-removed, rectangular window,
no overlap, their power spectra averaged; the RMS above the cutoff by Parseval over the averaged
spectrum, the peak at its resolution 1/(segment length)), as ``chatter_method`` says: the exact
spectrum needs the whole τ column in memory. ``J_hat_min``/``J_hat_max`` bound Ĵ over the run
(``J_hat`` is the final value), ``rms_tau_per_period`` is RMS τ per full period. Ĵ and F̂s are the
controller's signals ``J_hat`` and ``Fs_hat`` read by name (None for a controller that does not record
them). ``saturation_fraction`` counts a tick at the torque limit in force when its window was accumulated
(the final limit for a whole record).

``signals`` (:meth:`MetricsStream.signals`): every signal the controller declares,
by its name: unit, meaning and per axis the final value, minimum, maximum and RMS (of its finite values).
"""

from __future__ import annotations

import math
import tempfile

import numpy as np

from ..plant.model import JOINTS
from .record import Record

__all__ = ["compute_metrics", "CHATTER_CUTOFF_HZ", "CHATTER_EXACT_TICKS", "CHATTER_SEGMENT_TICKS", "LAST_PERIODS",
           "MetricsStream", "DisturbancePair", "torque_spectrum"]

# Hz: the torque content above it is chatter (eq 42's fundamental is 1/(2π) ≈ 0.16 Hz; its
# torque is smooth but for friction's sign steps).
CHATTER_CUTOFF_HZ = 3.0
# ticks: up to this many the τ column is kept for the exact spectrum (16 MiB for two axes), beyond it Welch
CHATTER_EXACT_TICKS = 1 << 20
CHATTER_SEGMENT_TICKS = 1 << 16  # ticks per Welch segment (65.5 s at 1 kHz: 0.015 Hz resolution)
LAST_PERIODS = 100  # periods of ``last_periods``: a long run's settled figures (scenarios/long/soak.toml)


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


class _Sum:
    """A running sum of float arrays, compensated (Neumaier): one term is returned to the bit."""

    def __init__(self, shape: tuple[int, ...]) -> None:
        self.s = np.zeros(shape)
        self.c = np.zeros(shape)

    def add(self, x: np.ndarray) -> None:
        t = self.s + x
        self.c += np.where(np.abs(self.s) >= np.abs(x), (self.s - t) + x, (x - t) + self.s)
        self.s = t

    @property
    def value(self) -> np.ndarray:
        return self.s + self.c


def _sq_sums(x: np.ndarray) -> np.ndarray:
    """Per column of ``x`` (rows, n): the sum of squares as ``_rms`` of that column alone sums it."""
    return np.array([np.sum(np.square(x[:, j])) for j in range(x.shape[1])])


def _abs_max(x: np.ndarray) -> np.ndarray:
    return np.array([np.max(np.abs(x[:, j])) for j in range(x.shape[1])])


class _Criteria:
    """Worst |e|, Σe² and Στ² per axis over the rows added, and their count: Tables 1-2's criteria."""

    def __init__(self, n: int) -> None:
        self.e2, self.tau2 = _Sum((n,)), _Sum((n,))
        self.worst = np.full(n, -np.inf)
        self.ticks = 0

    def add(self, e: np.ndarray, tau: np.ndarray) -> None:
        if len(e):
            self.e2.add(_sq_sums(e))
            self.tau2.add(_sq_sums(tau))
            self.worst = np.maximum(self.worst, _abs_max(e))
            self.ticks += len(e)

    def axis(self, j: int) -> dict[str, float | None]:
        if not self.ticks:
            return {"worst_e_deg": None, "rms_e_deg": None, "rms_tau": None}
        return {"worst_e_deg": _f(self.worst[j]), "rms_e_deg": _f(np.sqrt(self.e2.value[j] / self.ticks)),
                "rms_tau": _f(np.sqrt(self.tau2.value[j] / self.ticks))}


class _Welch:
    """Averaged power spectra of τ over non-overlapping, mean-removed segments of ``m`` ticks."""

    def __init__(self, m: int, n: int) -> None:
        self.buf = np.zeros((m, n))
        self.fill = 0
        self.power = np.zeros((m // 2 + 1, n))
        self.segments = 0

    def add(self, tau: np.ndarray) -> None:
        m = len(self.buf)
        while len(tau):
            c = min(m - self.fill, len(tau))
            self.buf[self.fill:self.fill + c] = tau[:c]
            self.fill, tau = self.fill + c, tau[c:]
            if self.fill == m:
                x = np.fft.rfft(self.buf - self.buf.mean(axis=0), axis=0)
                self.power += np.abs(x) ** 2
                self.segments += 1
                self.fill = 0

    def spectrum(self, dt: float, cutoff_hz: float) -> tuple[np.ndarray, np.ndarray]:
        """(RMS above ``cutoff_hz``, frequency of the largest line above it) per column; NaN without a segment."""
        m, n = len(self.buf), self.buf.shape[1]
        f = np.fft.rfftfreq(m, dt)
        above = f > cutoff_hz
        if not self.segments or not np.any(above):
            return np.full(n, np.nan), np.full(n, np.nan)
        p = self.power / self.segments
        w = np.where((np.arange(len(f)) == 0) | ((m % 2 == 0) & (np.arange(len(f)) == len(f) - 1)), 1.0, 2.0)
        rms = np.sqrt(np.sum((w[:, None] * p)[above], axis=0)) / m  # Parseval: Σh² = Σ w|X|² / m, RMS² = Σh² / m
        return rms, f[above][np.argmax(p[above], axis=0)]


class MetricsStream:
    """The metrics of :func:`compute_metrics`, accumulated from a record window by window.

    A :class:`~pantilt_mj.sim.loop.ClosedLoop` sink: call it with each window (rows ``0:size``, tick
    ``record.first`` first, windows in order). ``dt``: the control period (s); ``period``: the
    trajectory's T (s); ``torque_limit``: (n,) N·m, read at each window (events may change it);
    ``t_from``: the start (s) of :meth:`window`'s criteria (a scenario's first event).
    """

    def __init__(self, n: int, dt: float, period: float, torque_limit: np.ndarray, t_from: float = 0.0,
                 exact_chatter_ticks: int = CHATTER_EXACT_TICKS) -> None:
        self.n, self.dt, self.t_from = n, dt, float(t_from)
        self.per = int(round(period / dt)) if math.isfinite(dt) and math.isfinite(period) else 0
        self.torque_limit = torque_limit
        self.all, self.from_event, self.current = _Criteria(n), _Criteria(n), _Criteria(n)
        self.period_rows: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []  # (worst, rms e, rms τ) per period
        self.est = {k: _Sum((n,)) for k in ("q_rad", "qd_rad_s", "qdd_rad_s2")}
        self.sat = np.zeros(n, dtype=np.int64)
        self.J_min, self.J_max = np.full(n, np.inf), np.full(n, -np.inf)
        self.J_last, self.Fs_last = np.full(n, np.nan), np.full(n, np.nan)
        self.t_last: float | None = None
        self._exact_limit = exact_chatter_ticks
        self._tau: list[np.ndarray] | None = []
        self._welch = _Welch(CHATTER_SEGMENT_TICKS, n)
        self._signals: dict[str, tuple] = {}  # name: (signal, Σx², count, min, max, {"final": last row}) of finite x

    @property
    def ticks(self) -> int:
        return self.all.ticks

    def __call__(self, record: Record) -> None:
        if not record.size:
            return
        t = record.t
        e = np.degrees(record["q_des"] - record["q"])
        tau = record["tau"]
        self.all.add(e, tau)
        sel = t >= self.t_from - 1e-9
        self.from_event.add(e[sel], tau[sel])
        if self.per:
            k, first = 0, record.first
            while k < record.size:
                stop = min(record.size, ((first + k) // self.per + 1) * self.per - first)
                self.current.add(e[k:stop], tau[k:stop])
                if (first + stop) % self.per == 0:
                    c = self.current
                    self.period_rows.append((c.worst.copy(), np.sqrt(c.e2.value / self.per),
                                             np.sqrt(c.tau2.value / self.per)))
                    self.current = _Criteria(self.n)
                k = stop
        for key, (a, b) in {"q_rad": ("q_hat", "q"), "qd_rad_s": ("qd_hat", "qd"),
                            "qdd_rad_s2": ("qdd_hat", "qdd")}.items():
            self.est[key].add(np.sum(np.square(record[a] - record[b]), axis=0))
        self.sat += np.sum(np.abs(tau) >= self.torque_limit * (1 - 1e-12), axis=0)
        J = record.get("J_hat")
        self.J_min = np.minimum(self.J_min, np.min(J, axis=0))
        self.J_max = np.maximum(self.J_max, np.max(J, axis=0))
        self.J_last, self.Fs_last = J[-1].copy(), record.get("Fs_hat")[-1].copy()
        for sig in record.signals:
            x = record[sig.name]
            fin = [x[np.isfinite(x[:, j]), j] for j in range(self.n)]
            acc = self._signals.setdefault(sig.name, (sig, _Sum((self.n,)), np.zeros(self.n, dtype=np.int64),
                                                      np.full(self.n, np.inf), np.full(self.n, -np.inf), {}))
            acc[1].add(np.array([np.sum(np.square(v)) for v in fin]))
            acc[2][:] += [len(v) for v in fin]
            acc[3][:] = [min(m, np.min(v)) if len(v) else m for m, v in zip(acc[3], fin)]
            acc[4][:] = [max(m, np.max(v)) if len(v) else m for m, v in zip(acc[4], fin)]
            acc[5]["final"] = x[-1].copy()
        self.t_last = float(t[-1])
        if self._tau is not None:
            if self.ticks <= self._exact_limit:
                self._tau.append(tau.copy())
            else:
                self._tau = None
        self._welch.add(tau)

    def _chatter(self) -> tuple[np.ndarray, np.ndarray, str]:
        if self._tau is not None:
            tau = self._tau[0] if len(self._tau) == 1 else np.concatenate(self._tau) if self._tau else \
                np.zeros((0, self.n))
            return (*torque_spectrum(tau, self.dt), "exact")
        return (*self._welch.spectrum(self.dt, CHATTER_CUTOFF_HZ), "welch")

    def metrics(self, J_true: np.ndarray, Fs_true: np.ndarray) -> dict[str, object]:
        """The metrics of the windows so far by axis name (:func:`compute_metrics`'s dict)."""
        N = self.ticks
        chatter, peak_hz, method = self._chatter()
        rows = self.period_rows
        full = len(rows)
        axes: dict[str, object] = {}
        for j, name in enumerate(JOINTS):
            J_hat, Fs_hat = self.J_last[j], self.Fs_last[j]
            axes[name] = {
                **self.all.axis(j),
                "last_period": {
                    "worst_e_deg": _f(rows[-1][0][j]) if full else None,
                    "rms_e_deg": _f(rows[-1][1][j]) if full else None,
                    "rms_tau": _f(rows[-1][2][j]) if full else None,
                },
                "last_periods": _last_periods(rows, j),
                "rms_e_deg_per_period": [_f(r[1][j]) for r in rows],
                "rms_tau_per_period": [_f(r[2][j]) for r in rows],
                "chatter_tau": _f(chatter[j]),
                "tau_peak_hz": _f(peak_hz[j]),
                "J_hat": _f(J_hat),
                "J_hat_min": _f(self.J_min[j]) if N else None,
                "J_hat_max": _f(self.J_max[j]) if N else None,
                "J_true": float(J_true[j]),
                "Fs_hat": _f(Fs_hat),
                "Fs_true": float(Fs_true[j]),
                "Fs_rel_err": _f(abs(Fs_hat - Fs_true[j]) / Fs_true[j]) if Fs_true[j] > 0 else None,
                "J_rel_err": _f(abs(J_hat - J_true[j]) / J_true[j]) if J_true[j] > 0 else None,
                "estimate_rms_err": {k: _f(np.sqrt(v.value[j] / N)) if N else None for k, v in self.est.items()},
                "saturation_fraction": _f(self.sat[j] / N) if N else 0.0,
            }
        return {"ticks": int(N), "t_end": _f(self.t_last) if N else 0.0, "periods": full,
                "chatter_cutoff_hz": CHATTER_CUTOFF_HZ, "chatter_method": method, "axes": axes}

    def signals(self) -> dict[str, object]:
        """metrics.json's ``signals``: per declared signal of the controller, its unit and meaning and per axis
        ``final``, ``min``, ``max`` and ``rms`` over the windows so far (None where not finite)."""
        out: dict[str, object] = {}
        for name, (sig, sq, cnt, mn, mx, last) in self._signals.items():
            axes = {}
            for j, ax in enumerate(JOINTS):
                some = cnt[j] > 0
                axes[ax] = {"final": _f(last["final"][j]), "min": _f(mn[j]) if some else None,
                            "max": _f(mx[j]) if some else None,
                            "rms": _f(np.sqrt(sq.value[j] / cnt[j])) if some else None}
            out[name] = {"unit": sig.unit, "meaning": sig.meaning, "axes": axes}
        return out

    def window(self) -> dict[str, object]:
        """metrics.json's ``from_first_event``: the Table 1-2 criteria over the ticks at or after ``t_from`` (s), a
        scenario's stress window."""
        w = self.from_event
        axes = {name: w.axis(j) for j, name in enumerate(JOINTS)}
        return {"t_from": self.t_from, "ticks": int(w.ticks), "axes": axes}


def _last_periods(rows: list[tuple[np.ndarray, np.ndarray, np.ndarray]], j: int) -> dict[str, object]:
    """Worst |e|, RMS e and RMS τ of axis ``j`` over the last :data:`LAST_PERIODS` full periods (or all, if fewer)."""
    tail = rows[-LAST_PERIODS:]
    if not tail:
        return {"periods": 0, "worst_e_deg": None, "rms_e_deg": None, "rms_tau": None}
    return {"periods": len(tail), "worst_e_deg": _f(max(r[0][j] for r in tail)),
            "rms_e_deg": _f(np.sqrt(np.mean([r[1][j] ** 2 for r in tail]))),  # periods of equal length
            "rms_tau": _f(np.sqrt(np.mean([r[2][j] ** 2 for r in tail])))}


def _record_dt(record: Record) -> float:
    t = record.t
    return float(t[1] - t[0]) if len(t) > 1 else float("nan")


def compute_metrics(
    record: Record,
    period: float,
    J_true: np.ndarray,
    Fs_true: np.ndarray,
    torque_limit: np.ndarray,
) -> dict[str, object]:
    """Metrics of a whole ``record`` by axis name (:class:`MetricsStream`, one window). ``period``: the
    trajectory's T (s)."""
    stream = MetricsStream(record.n, _record_dt(record), period, torque_limit)
    stream(record)
    return stream.metrics(J_true, Fs_true)


class DisturbancePair:
    """The disturbance block of a run and its undisturbed twin, window by window in bounded memory.

    :meth:`disturbed` is a sink of the disturbed run: its q and τ go to a temporary file (16 n bytes a
    tick; removed on :meth:`close`), not to memory. :meth:`undisturbed` is a sink of the twin, run after
    it: each window is paired tick by tick with the disturbed run's same ticks, over the ticks both ran
    (a diverged run is shorter). The errors are the true ones (q_d − q), so the paired difference is
    q_without − q_with. One window each gives the whole records' figures to the bit.
    """

    def __init__(self, n: int) -> None:
        self.n = n
        self._file = tempfile.TemporaryFile()
        self._ticks = 0
        self._crit = _Criteria(n)

    def disturbed(self, record: Record) -> None:
        if record.size:
            np.concatenate([record["q"], record["tau"]], axis=1).tofile(self._file)
            self._ticks += record.size

    def undisturbed(self, record: Record) -> None:
        a = record.first
        c = min(record.size, self._ticks - a)
        if c <= 0:
            return
        self._file.seek(a * 2 * self.n * 8)
        other = np.fromfile(self._file, count=c * 2 * self.n).reshape(c, 2 * self.n)
        q, tau = other[:, :self.n], other[:, self.n:]
        self._crit.add(np.degrees(record["q"][:c] - q), tau - record["tau"][:c])

    def axes(self) -> dict[str, dict[str, float | None]]:
        """Per axis: ``rms_e_deg``, ``worst_e_deg``, ``rms_tau`` of the pairs so far (None without one)."""
        out = {}
        for j, name in enumerate(JOINTS):
            c = self._crit.axis(j)
            out[name] = {k: c[k] for k in ("rms_e_deg", "worst_e_deg", "rms_tau")}
        return out

    def close(self) -> None:
        self._file.close()
