"""The hybrid learning-adaptive law of paper §3.1, eq (14), (20)-(25).

Pure numpy + numba, no MuJoCo. One law serves both variants:

* ``afb=True`` is the paper's controller: ë in Z and in the learning term
  (eq 20, 22), ``W = [diag(q̈) diag(sgn q̇)]`` and ``Φ = [J, Fs]``
  (Property 4, eq 23-24).
* ``afb=False`` is the paper's comparison "without AFB", read as in
  docs/paper-readings.md (Tables 1-2): K2 = 0, no acceleration anywhere, ``W =
  diag(sgn q̇)``, ``Φ = Fs``. The kernel never reads an acceleration then.

``regressor="measured"`` (default, eq 23 as printed) builds W from the
observer's q̂̇, q̂̈; ``"desired"`` uses q̇_d, q̈_d (desired compensation),
offered beside it, never instead.

Ablation switches (docs/afb.md, "Ablation"), each off by default, i.e. the
law as printed:

* ``acc_in_delta=False`` drops ë from ‖Z‖ (eq 20) in the robust gain κδ² of
  eq (21); ë stays in the learning term.
* ``adaptation_regressor`` builds the W of the adaptation Φ̂̇ = Υ Wᵀ r_h
  (eq 24) from another source than the W of the feedforward τ_a = W Φ̂
  (eq 23); default: the same as ``regressor``.
* ``no_afb_feedforward=True`` (only with ``afb=False``) keeps the inertia
  feedforward in the no-AFB reading: Φ = [J, Fs], W = [diag(q̈_d)
  diag(sgn v)] with v = q̂̇ or q̇_d as ``regressor`` says. No acceleration
  estimate is read anywhere.

Learning-memory robustness (repetitive control; docs/afb.md, "Long
horizons"), each off by default:

* ``q_filter_hz > 0``: a zero-phase low-pass FIR Q on the delayed memory
  read, ϑ̂(t) = sat_α(Q ϑ̂(t − T)) + …; the taps span stored samples around
  t − T only (never newer than t − Δt), so the filter is realisable.
* ``memory_leak = λ``: ϑ̂(t) = (1 − λ) sat_α(Q ϑ̂(t − T)) + …, i.e. the
  stored value shrinks by the factor (1 − λ) every period.
* ``phi_min``/``phi_max``: Φ̂ is projected into [phi_min, phi_max] after each
  adaptation step (eq 24).

Torque saturation and wind-up: τ is clipped to ±τ_max. On a joint whose
command is saturated and whose filtered error r_h pushes further into the
limit, the tick (a) does not integrate e (conditional integration), (b)
stores the delayed learning value ``sat_α(ϑ̂(t−T))`` in the memory instead of
adding ``K1 r_h + K2 ë`` to it, and (c) does not adapt Φ̂. Off with
``anti_windup=False``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba
import numpy as np

from ..errors import UserError
from .signals import Signal

__all__ = ["LawConfig", "HybridLaw", "TorqueLimited", "law_step", "q_filter_taps", "gain_check", "GainCheck", "SIGNALS"]

#: what the law records (its ``sig`` rows, in this order); the repetitive reading records the same
SIGNALS = (
    Signal("theta_hat", "N·m", "learning feedforward ϑ̂ (eq 22)"),
    Signal("J_hat", "kg·m²", "adaptive motor-inertia estimate Ĵ (eq 24; NaN without a J column)"),
    Signal("Fs_hat", "N·m", "adaptive static-friction estimate F̂s (eq 24)"),
    Signal("delta", "1", "robust-gain factor δ = δ0 + δ1‖Z‖ of the gain κδ² (eq 21; one value, on both joints)"),
)

# Rows of the per-joint gain array ``gains`` (shape (G_ROWS, n)); G_PHI_*: the bounds of Φ̂'s projection.
(G_GAMMA1, G_GAMMA2, G_LAMBDA, G_K1, G_K2, G_ALPHA, G_TAUMAX, G_UPS_J, G_UPS_F,
 G_PHI_MIN_J, G_PHI_MIN_F, G_PHI_MAX_J, G_PHI_MAX_F) = range(13)
G_ROWS = 13
# Entries of the scalar array ``scal`` (shape (S_LEN + number of Q taps,)): S_LEN scalars, then the Q-filter's
# taps; tap m weighs the memory sample S_Q_FIRST + m ticks old (linear interpolation of a fractional period
# folded in). S_JCOL: Φ has a J column (AFB, or no-AFB with inertia feedforward); S_ADAPT_DESIRED: the
# adaptation's W from q̇_d, q̈_d; S_LEAK: memory_leak; S_Q_TAPS: number of taps (0: no Q-filter).
(S_KAPPA, S_DELTA0, S_DELTA1, S_DT, S_AFB, S_DESIRED, S_DELAY_INT, S_DELAY_FRAC, S_ANTIWINDUP,
 S_ACC_IN_DELTA, S_ADAPT_DESIRED, S_JCOL, S_LEAK, S_Q_TAPS, S_Q_FIRST) = range(15)
S_LEN = 15


@numba.njit(cache=True)
def _sat(x: float, a: float) -> float:
    """sat_α of eq (25)."""
    if x >= a:
        return a
    if x <= -a:
        return -a
    return x


@numba.njit(cache=True)
def _sgn(x: float) -> float:
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return 0.0


@numba.njit(cache=True)
def _delayed(mem: np.ndarray, k: int, i: int, j: int) -> float:
    """The stored ϑ̂ of tick ``k - i`` (0 before the first tick)."""
    idx = k - i
    if idx < 0:
        return 0.0
    return mem[idx % mem.shape[0], j]


@numba.njit(cache=True)
def _memory_read(mem: np.ndarray, k: int, j: int, scal: np.ndarray) -> float:
    """ϑ̂(t − T) of joint j: linearly interpolated for non-integer T/dt, Q-filtered when taps are given."""
    ntaps = int(scal[S_Q_TAPS])
    if ntaps == 0:
        di = int(scal[S_DELAY_INT])
        frac = scal[S_DELAY_FRAC]
        return (1.0 - frac) * _delayed(mem, k, di, j) + frac * _delayed(mem, k, di + 1, j)
    newest = k - int(scal[S_Q_FIRST])  # tick of the youngest sample a tap reaches; tap m: tick newest − m
    size = mem.shape[0]
    pos = newest % size if newest >= 0 else 0
    acc = 0.0
    for m in range(min(ntaps, newest + 1)):  # samples before tick 0 are 0
        acc += scal[S_LEN + m] * mem[pos, j]
        pos = pos - 1 if pos > 0 else size - 1
    return acc


@numba.njit(cache=True)
def _regressor(from_desired: bool, afb: bool, jcol: bool, est: np.ndarray, des: np.ndarray,
               j: int) -> tuple[float, float]:
    """The velocity and acceleration W uses (eq 23): q̇_d, q̈_d or q̂̇, q̂̈; q̈_d without AFB; 0 without a J column."""
    if from_desired:
        return des[1, j], (des[2, j] if jcol else 0.0)
    if not jcol:
        return est[1, j], 0.0
    return est[1, j], (est[2, j] if afb else des[2, j])


@numba.njit(cache=True)
def _clamp(x: float, lo: float, hi: float) -> float:
    if x < lo:
        return lo
    if x > hi:
        return hi
    return x


@numba.njit(cache=True)
def law_step(
    k: int,
    est: np.ndarray,
    des: np.ndarray,
    gains: np.ndarray,
    scal: np.ndarray,
    int_e: np.ndarray,
    mem: np.ndarray,
    phi: np.ndarray,
    out: np.ndarray,
    sig: np.ndarray,
) -> float:
    """One control tick of the law.

    k: tick index (t = k·dt). est: (3, n) estimates q̂, q̂̇, q̂̈. des: (3, n)
    q_d, q̇_d, q̈_d. gains: (G_ROWS, n). scal: (S_LEN + taps,). State, updated
    in place: int_e (n,) ∫e dt; mem (M, n) the learning memory ring; phi (2n,)
    Φ̂ = [Ĵ, F̂s]. out: (4, n) rows e, r_h, τ (saturated), τ unsaturated.
    sig: (4, n) the recorded signals, :data:`SIGNALS` order (ϑ̂, Ĵ after this tick's
    adaptation or NaN without a J column, F̂s, δ). Returns ‖Z‖ (eq 20).
    """
    n = est.shape[1]
    kappa = scal[S_KAPPA]
    dt = scal[S_DT]
    afb = scal[S_AFB] != 0.0
    desired = scal[S_DESIRED] != 0.0
    adapt_desired = scal[S_ADAPT_DESIRED] != 0.0
    jcol = scal[S_JCOL] != 0.0
    acc_in_delta = afb and scal[S_ACC_IN_DELTA] != 0.0
    keep = 1.0 - scal[S_LEAK]
    antiwindup = scal[S_ANTIWINDUP] != 0.0

    z2 = 0.0
    for j in range(n):
        e = des[0, j] - est[0, j]  # eq (12)
        ed = des[1, j] - est[1, j]
        int_e[j] += e * dt
        r = ed + gains[G_GAMMA1, j] * e + gains[G_GAMMA2, j] * int_e[j]  # eq (14)
        out[0, j] = e
        out[1, j] = r
        z2 += e * e + r * r
        if acc_in_delta:
            edd = des[2, j] - est[2, j]
            z2 += edd * edd  # eq (20)
    znorm = math.sqrt(z2)
    delta = scal[S_DELTA0] + scal[S_DELTA1] * znorm

    for j in range(n):
        r = out[1, j]
        edd = des[2, j] - est[2, j] if afb else 0.0
        a = gains[G_ALPHA, j]
        kept = keep * _sat(_memory_read(mem, k, j, scal), a)  # ϑ̂(t − T), leaked
        learn = gains[G_K1, j] * r + (gains[G_K2, j] * edd if afb else 0.0)
        th = kept + learn  # eq (22)
        vel, acc = _regressor(desired, afb, jcol, est, des, j)
        tau_a = phi[n + j] * _sgn(vel)  # eq (23): W Φ̂
        if jcol:
            tau_a += phi[j] * acc
        tau = gains[G_LAMBDA, j] * r + kappa * delta * delta * r + th + tau_a  # eq (21)
        lim = gains[G_TAUMAX, j]
        sat = tau > lim or tau < -lim
        windup = antiwindup and sat and r * tau > 0.0
        if windup:
            int_e[j] -= out[0, j] * dt
            mem[k % mem.shape[0], j] = kept
        else:
            mem[k % mem.shape[0], j] = th
            if adapt_desired != desired:
                vel, acc = _regressor(adapt_desired, afb, jcol, est, des, j)
            phi[n + j] = _clamp(phi[n + j] + dt * gains[G_UPS_F, j] * _sgn(vel) * r,  # eq (24)
                                gains[G_PHI_MIN_F, j], gains[G_PHI_MAX_F, j])
            if jcol:
                phi[j] = _clamp(phi[j] + dt * gains[G_UPS_J, j] * acc * r, gains[G_PHI_MIN_J, j], gains[G_PHI_MAX_J, j])
        out[2, j] = _sat(tau, lim)
        out[3, j] = tau
        sig[0, j] = th
        sig[1, j] = phi[j] if jcol else np.nan
        sig[2, j] = phi[n + j]
        sig[3, j] = delta
    return znorm


def q_filter_taps(cutoff_hz: float, dt: float, delay_ticks: float) -> tuple[np.ndarray, int]:
    """The zero-phase Q-filter over the memory, as taps over memory ages (ticks).

    A symmetric (linear-phase) Hamming-window FIR low-pass of ``2M + 1`` taps,
    M = ceil(2 / (cutoff·dt)) (a window 4/cutoff s long: −6 dB at the cutoff,
    transition band about ±0.4·cutoff), unit DC gain, centred on the age
    ``delay_ticks`` = T/dt: Q has no phase at any frequency. The linear
    interpolation of a fractional T/dt is folded into the taps. Returns
    (taps, age of the first tap); the youngest tap must be at least 1 tick old.
    """
    from scipy import signal  # here: importing scipy.signal costs every run's start-up ~0.5 s

    fs = 1.0 / dt
    if not cutoff_hz < fs / 2:
        raise UserError(f"controller.q_filter_hz: must be below the Nyquist frequency {fs / 2:g} Hz, got {cutoff_hz}")
    half = int(math.ceil(2.0 * fs / cutoff_hz))
    di = int(math.floor(delay_ticks + 1e-9))
    frac = max(delay_ticks - di, 0.0)
    if half > di - 1:
        raise UserError(f"controller.q_filter_hz: the filter ({2 * half / fs:.3g} s) must be shorter than one period; "
                        f"cutoff at least {2 * fs / (di - 1):.3g} Hz, got {cutoff_hz}")
    h = signal.firwin(2 * half + 1, cutoff_hz, fs=fs)  # eq (22) with Q: sat_α(Q ϑ̂(t − T))
    taps = np.zeros(2 * half + 2)
    taps[:-1] += (1.0 - frac) * h
    taps[1:] += frac * h
    return taps, di - half


def _diag_positive(name: str, v: object, n: int, allow_zero: bool = False) -> np.ndarray:
    """Validate a diagonal gain given as n numbers (or an n×n diagonal matrix)."""
    a = np.asarray(v, dtype=float)
    if a.ndim == 2:
        if a.shape != (n, n) or np.any(a != np.diag(np.diag(a))):
            raise UserError(f"controller.{name}: must be diagonal {n}x{n}, got {v!r}")
        a = np.diag(a).copy()
    if a.shape != (n,):
        raise UserError(f"controller.{name}: must have {n} entries, got {v!r}")
    if not np.all(np.isfinite(a)):
        raise UserError(f"controller.{name}: must be finite, got {v!r}")
    if np.any(a < 0) or (not allow_zero and np.any(a == 0)):
        kind = "non-negative" if allow_zero else "positive"
        raise UserError(f"controller.{name}: must be {kind}, got {v!r}")
    return a


class TorqueLimited:
    """The actuator limits a controller saturates at (its ``gains`` row G_TAUMAX, N·m): read and changed here,
    by the loop when the actuator's limit changes (a scenario event), never by index from outside."""

    gains: np.ndarray

    @property
    def torque_limit(self) -> np.ndarray:
        """The limits (N·m), shape (n,), a read-only view."""
        v = self.gains[G_TAUMAX].view()
        v.flags.writeable = False
        return v

    def set_torque_limit(self, j: int, value: float) -> None:
        """Joint ``j``'s limit becomes ``value`` (N·m), from this tick on."""
        self.gains[G_TAUMAX, j] = value


@dataclass(frozen=True)
class LawConfig:
    """Gains and readings of the hybrid law. Defaults: eq (43)-(44).

    Gamma1, Gamma2 [1/s, 1/s²], Lambda [N·m·s/rad], K1 [N·m·s/rad], K2
    [N·m·s²/rad], Upsilon (2n: J entries then Fs entries) — diagonal entries.
    kappa, delta0, delta1: eq (21) with δ(s) = δ0 + δ1 s (docs/paper-readings.md,
    eq 21 row; κ = 1e4 meets condition (33) with K2 = 0.01, δ small so that
    κδ² ≈ 1 N·m·s/rad at ‖Z‖ = 0). The ablation and memory options are in
    the module docstring; q_filter_hz in Hz, memory_leak a fraction per
    period, phi_min/phi_max (2n, J entries then Fs entries, kg·m² and N·m).
    """

    Gamma1: tuple[float, ...] = (20.0, 14.0)
    Gamma2: tuple[float, ...] = (20.0, 20.0)
    Lambda: tuple[float, ...] = (40.0, 12.0)
    K1: tuple[float, ...] = (30.0, 10.0)
    K2: tuple[float, ...] = (0.01, 0.01)
    Upsilon: tuple[float, ...] = (20.0, 20.0, 20.0, 20.0)
    kappa: float = 1.0e4
    delta0: float = 0.01
    delta1: float = 0.01
    afb: bool = True
    regressor: str = "measured"
    anti_windup: bool = True
    phi0: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)
    acc_in_delta: bool = True
    adaptation_regressor: str | None = None
    no_afb_feedforward: bool = False
    q_filter_hz: float = 0.0
    memory_leak: float = 0.0
    phi_min: tuple[float, ...] | None = None
    phi_max: tuple[float, ...] | None = None

    @property
    def has_J(self) -> bool:
        """Φ has a J column: the AFB law, or no-AFB with inertia feedforward."""
        return self.afb or self.no_afb_feedforward


@dataclass
class HybridLaw(TorqueLimited):
    """The law with its state, for n joints at control period ``dt`` (s).

    ``period`` is the controller's T (s); ``alpha`` the bounds of eq (18)
    (N·m, shape (n,)); ``tau_max`` the actuator limits (N·m, shape (n,)).
    """

    config: LawConfig
    n: int
    dt: float
    period: float
    alpha: np.ndarray
    tau_max: np.ndarray
    gains: np.ndarray = field(init=False, repr=False)
    scal: np.ndarray = field(init=False, repr=False)
    int_e: np.ndarray = field(init=False, repr=False)
    mem: np.ndarray = field(init=False, repr=False)
    phi: np.ndarray = field(init=False, repr=False)
    out: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        c, n = self.config, self.n
        if not (np.isfinite(self.dt) and self.dt > 0):
            raise UserError(f"simulation.control_rate: control period must be positive, got {self.dt}")
        if not (np.isfinite(self.period) and self.period > 0):
            raise UserError(f"controller.period: must be positive, got {self.period}")
        if self.period < self.dt:
            raise UserError(f"controller.period: must be at least one control period, got {self.period}")
        adapt = c.regressor if c.adaptation_regressor is None else c.adaptation_regressor
        for name, v in (("regressor", c.regressor), ("adaptation_regressor", adapt)):
            if v not in ("measured", "desired"):
                raise UserError(f"controller.{name}: must be 'measured' or 'desired', got {v!r}")
        if c.afb and c.no_afb_feedforward:
            raise UserError("controller.no_afb_feedforward: only for a variant with afb = false, got true")
        if not (np.isfinite(c.q_filter_hz) and c.q_filter_hz >= 0):
            raise UserError(f"controller.q_filter_hz: must be finite and non-negative, got {c.q_filter_hz!r}")
        if not (np.isfinite(c.memory_leak) and 0 <= c.memory_leak < 1):
            raise UserError(f"controller.memory_leak: must be in [0, 1), got {c.memory_leak!r}")
        for name in ("kappa", "delta0", "delta1"):
            v = getattr(c, name)
            if not (np.isfinite(v) and v >= 0):
                raise UserError(f"controller.{name}: must be finite and non-negative, got {v!r}")
        g = np.zeros((G_ROWS, n))
        g[G_GAMMA1] = _diag_positive("Gamma1", c.Gamma1, n)
        g[G_GAMMA2] = _diag_positive("Gamma2", c.Gamma2, n, allow_zero=True)
        g[G_LAMBDA] = _diag_positive("Lambda", c.Lambda, n)
        g[G_K1] = _diag_positive("K1", c.K1, n, allow_zero=True)
        g[G_K2] = _diag_positive("K2", c.K2, n, allow_zero=True) if c.afb else 0.0
        g[G_ALPHA] = _diag_positive("alpha", self.alpha, n)
        g[G_TAUMAX] = _diag_positive("torque_limit", self.tau_max, n)
        ups = _diag_positive("Upsilon", c.Upsilon, 2 * n, allow_zero=True)
        g[G_UPS_J], g[G_UPS_F] = ups[:n], ups[n:]
        phi0 = np.asarray(c.phi0, dtype=float)
        if phi0.shape != (2 * n,) or not np.all(np.isfinite(phi0)):
            raise UserError(f"controller.phi0: must be {2 * n} finite numbers, got {c.phi0!r}")
        lo = self._bound("phi_min", c.phi_min, -np.inf)
        hi = self._bound("phi_max", c.phi_max, np.inf)
        if np.any(lo > hi):
            raise UserError(f"controller.phi_min: must not exceed phi_max, got {c.phi_min!r} and {c.phi_max!r}")
        if np.any(phi0 < lo) or np.any(phi0 > hi):
            raise UserError(f"controller.phi0: must lie within [phi_min, phi_max], got {c.phi0!r}")
        g[G_PHI_MIN_J], g[G_PHI_MIN_F], g[G_PHI_MAX_J], g[G_PHI_MAX_F] = lo[:n], lo[n:], hi[:n], hi[n:]
        self.gains = g
        ratio = self.period / self.dt
        di = int(np.floor(ratio + 1e-9))
        frac = max(ratio - di, 0.0)
        taps, first = (q_filter_taps(c.q_filter_hz, self.dt, ratio) if c.q_filter_hz > 0
                       else (np.zeros(0), 0))
        s = np.zeros(S_LEN + len(taps))
        s[[S_KAPPA, S_DELTA0, S_DELTA1, S_DT]] = c.kappa, c.delta0, c.delta1, self.dt
        s[S_AFB] = float(c.afb)
        s[S_DESIRED] = float(c.regressor == "desired")
        s[S_DELAY_INT], s[S_DELAY_FRAC] = di, frac
        s[S_ANTIWINDUP] = float(c.anti_windup)
        s[S_ACC_IN_DELTA] = float(c.acc_in_delta)
        s[S_ADAPT_DESIRED] = float(adapt == "desired")
        s[S_JCOL] = float(c.has_J)
        s[S_LEAK] = c.memory_leak
        s[S_Q_TAPS], s[S_Q_FIRST] = len(taps), first
        s[S_LEN:] = taps
        self.scal = s
        # the ring holds the sample being written and every sample a read reaches (the oldest: di + 1 ticks,
        # or the Q window's oldest tap)
        oldest = first + len(taps) - 1 if len(taps) else di + 1
        self.mem = np.zeros((oldest + 1, n))
        self._phi0 = phi0
        self.int_e = np.zeros(n)
        self.phi = phi0.copy()
        self.out = np.zeros((4, n))
        self.signals = SIGNALS
        self.sig = np.full((len(SIGNALS), n), np.nan)
        self.reset()

    def _bound(self, name: str, v: object, default: float) -> np.ndarray:
        """phi_min / phi_max as 2n numbers (kg·m² then N·m); ``default`` (±inf) when not given."""
        if v is None:
            return np.full(2 * self.n, default)
        a = np.asarray(v, dtype=float)
        if a.shape != (2 * self.n,) or np.any(np.isnan(a)):
            raise UserError(f"controller.{name}: must be {2 * self.n} numbers, got {v!r}")
        return a

    def reset(self) -> None:
        """Zero the integral and the learning memory; Φ̂ back to ``phi0``."""
        self.int_e[:] = 0.0
        self.mem[:] = 0.0
        self.phi[:] = self._phi0

    def update(self, k: int, est: np.ndarray, des: np.ndarray) -> np.ndarray:
        """One tick (Python entry, for tests and tools); returns the (4, n) outputs (``sig``: the signals)."""
        law_step(k, np.ascontiguousarray(est, dtype=float), np.ascontiguousarray(des, dtype=float),
                 self.gains, self.scal, self.int_e, self.mem, self.phi, self.out, self.sig)
        return self.out

    @property
    def J_hat(self) -> np.ndarray:
        """Ĵ (kg·m²), shape (n,); NaN when Φ has no J column (no-AFB without inertia feedforward)."""
        return self.phi[: self.n] if self.config.has_J else np.full(self.n, np.nan)

    @property
    def Fs_hat(self) -> np.ndarray:
        """F̂s (N·m), shape (n,)."""
        return self.phi[self.n :]


@dataclass(frozen=True)
class GainCheck:
    """The sufficient condition (33) for a set of gains.

    Each term is reported two ways: the matrix 2-norm as printed, and the
    smallest eigenvalue, which is what the bound in (40) actually needs (for
    diagonal gains the two differ whenever the entries differ).
    """

    terms: dict[str, tuple[float, float]]
    bound: float

    @property
    def passed(self) -> bool:
        """True when every term's smallest eigenvalue exceeds 1/(4κ)."""
        return all(lam > self.bound for _, lam in self.terms.values())

    @property
    def passed_as_printed(self) -> bool:
        return all(norm > self.bound for norm, _ in self.terms.values())

    def to_dict(self) -> dict[str, object]:
        return {
            "bound_1_over_4kappa": self.bound,
            "terms": {k: {"norm2": a, "min_eig": b} for k, (a, b) in self.terms.items()},
            "passed": self.passed,
            "passed_as_printed": self.passed_as_printed,
        }

    def format(self) -> str:
        lines = [f"Sufficient condition (33): min(...) > 1/(4 kappa) = {self.bound:.3g}"]
        for k, (a, b) in self.terms.items():
            ok = "pass" if b > self.bound else "FAIL"
            lines.append(f"  {k:<22} 2-norm {a:>10.4g}   min eig {b:>10.4g}   {ok}")
        lines.append(f"  overall: {'pass' if self.passed else 'FAIL'}"
                     f" (as printed, with 2-norms: {'pass' if self.passed_as_printed else 'FAIL'})")
        return "\n".join(lines)


def gain_check(config: LawConfig, n: int = 2) -> GainCheck:
    """Evaluate condition (33) for ``config`` (K2 is 0 without AFB)."""
    def diag(name: str) -> np.ndarray:
        return np.diag(_diag_positive(name, getattr(config, name), n, allow_zero=True))
    g1 = diag("Gamma1")
    lam = diag("Lambda") + diag("K1").T @ diag("K1") / 2.0
    k2 = diag("K2") if config.afb else np.zeros((n, n))
    kk = k2.T @ k2 / 2.0
    terms = {}
    for name, mtx in (("Gamma1", g1), ("Lambda + K1'K1/2", lam), ("K2'K2/2", kk)):
        terms[name] = (float(np.linalg.norm(mtx, 2)), float(np.linalg.eigvalsh(mtx).min()))
    bound = 1.0 / (4.0 * config.kappa) if config.kappa > 0 else float("inf")
    return GainCheck(terms=terms, bound=bound)
