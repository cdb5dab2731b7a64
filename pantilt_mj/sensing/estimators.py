"""The estimator report: how well each estimator recovers velocity and acceleration.

Drives the encoder (:mod:`pantilt_mj.sensing.encoder`) with the *true* desired
trajectory (eq 42 by default; no plant, no controller) and feeds the readings to
every estimator of :mod:`pantilt_mj.sensing.observer`: the cascaded HGO of eq (1)-(4),
the single HGO of eq (1)-(2) (velocity only), backward/double finite
differences and first-order-filtered differences. For each estimator and joint
it reports, over ``skip ≤ t < duration``:

- RMS and worst-case error of velocity (rad/s) and acceleration (rad/s²)
  against the trajectory's closed-form derivatives at the same tick;
- the lag (s): the least-squares delay ``d̂ = −⟨e, ḟ⟩ / ⟨ḟ, ḟ⟩`` with
  ``e = f̂ − f`` the error and ``ḟ`` the truth's derivative (q̈ for velocity,
  q⃛ for acceleration), i.e. the delay d minimising ‖f̂(t) − f(t − d)‖ to first
  order in d. It is the cross-correlation peak for d ≪ period, is insensitive
  to gain errors and to second-order terms over whole periods, and is not
  fooled by differenced (high-pass) quantization noise. Positive = estimate
  lags the truth;
- the residual (same unit as the error): RMS of ``e + d̂ ḟ``, the error left
  once the best pure delay is removed — mostly noise, the part a control law
  would see as chatter.

Estimates at tick k are those returned by ``update(y_k)``, compared with the
truth at t_k = k·dt.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from .encoder import Encoder, EncoderConfig, encoder_read
from ..errors import UserError
from .observer import (
    BackwardDifference,
    CascadedHGO,
    Estimator,
    FilteredDifference,
    HighGainObserver,
    ObserverConfig,
)
from ..trajectory import PaperTrajectory, Trajectory

__all__ = ["EstimatorStats", "EstimatorReport", "estimator_report", "format_report", "run_estimator"]

#: Labels of the estimators in the report, in order.
LABELS: dict[str, str] = {
    "chgo": "CHGO eq (1)-(4)",
    "hgo": "HGO eq (1)-(2)",
    "backdiff": "backward / double diff",
    "filtdiff": "filtered diff",
}


@dataclass(frozen=True)
class EstimatorStats:
    """Errors of one estimator on one joint (SI units; lags in s).

    NaN where the estimator gives no such estimate (the single HGO has no
    acceleration).
    """

    estimator: str
    joint: int
    joint_name: str
    vel_rms: float
    vel_max: float
    vel_lag: float
    vel_resid: float
    acc_rms: float
    acc_max: float
    acc_lag: float
    acc_resid: float


def _json_float(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


@dataclass
class EstimatorReport:
    """Result of :func:`estimator_report`: settings and one row per estimator and joint."""

    dt: float
    duration: float
    skip: float
    seed: int | None
    encoder: EncoderConfig
    observer: ObserverConfig
    filter_tau: float
    trajectory: str
    rows: list[EstimatorStats] = field(default_factory=list)

    def get(self, estimator: str, joint: int) -> EstimatorStats:
        """The row of ``estimator`` (``"chgo"``, ``"hgo"``, ``"backdiff"``, ``"filtdiff"``) for ``joint``."""
        for r in self.rows:
            if r.estimator == estimator and r.joint == joint:
                return r
        raise KeyError(f"no row for estimator {estimator!r}, joint {joint}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (NaN → null)."""
        return {
            "settings": {
                "dt_s": self.dt,
                "duration_s": self.duration,
                "skip_s": self.skip,
                "seed": self.seed,
                "encoder": asdict(self.encoder),
                "observer": {k: (list(v) if isinstance(v, (list, tuple)) else v) for k, v in asdict(self.observer).items()},
                "filter_tau_s": self.filter_tau,
                "trajectory": self.trajectory,
            },
            "units": {"vel": "rad/s", "acc": "rad/s^2", "lag": "s"},
            "lag_method": "least-squares delay -<e, f'>/<f', f'> (positive = estimate lags truth)",
            "rows": [{k: _json_float(v) for k, v in asdict(r).items()} for r in self.rows],
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "EstimatorReport":
        """The report :meth:`to_dict` gave (null → NaN): a stored report, printed again by :func:`format_report`."""
        s = d["settings"]
        rows = [EstimatorStats(**{k: (math.nan if v is None else v) for k, v in r.items()}) for r in d["rows"]]
        obs = {k: (tuple(v) if isinstance(v, list) else v) for k, v in s["observer"].items()}
        return cls(dt=s["dt_s"], duration=s["duration_s"], skip=s["skip_s"], seed=s["seed"],
                   encoder=EncoderConfig(**s["encoder"]), observer=ObserverConfig(**obs),
                   filter_tau=s["filter_tau_s"], trajectory=s["trajectory"], rows=rows)


def run_estimator(estimator: Estimator, y: np.ndarray) -> np.ndarray:
    """Reset ``estimator`` at ``y[0]`` and feed it every reading.

    ``y`` rad, shape ``(k, n)``; returns the estimates, shape ``(k, 3, n)``
    (position rad, velocity rad/s, acceleration rad/s²).
    """
    k = y.shape[0]
    est = np.empty((k, 3, y.shape[1]))
    estimator.reset(y[0])
    for i in range(k):
        est[i] = estimator.update(y[i])
    return est


def _stats(est: np.ndarray, truth: np.ndarray, dtruth: np.ndarray) -> tuple[float, float, float, float]:
    """RMS, max |error|, least-squares lag and residual of one estimate series."""
    if not np.all(np.isfinite(est)):
        return (math.nan,) * 4
    e = est - truth
    rms = float(np.sqrt(np.mean(e**2)))
    worst = float(np.max(np.abs(e)))
    # numpy's own sums, not np.dot: BLAS splits a long dot product by its thread count, so its last bits
    # would depend on the machine's cores (a stored report is compared to the bit)
    den = float(np.sum(dtruth * dtruth))
    lag = -float(np.sum(e * dtruth)) / den if den > 0 else math.nan
    resid = float(np.sqrt(np.mean((e + lag * dtruth) ** 2))) if den > 0 else math.nan
    return rms, worst, lag, resid


def _check_pos(name: str, v: object, allow_zero: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise UserError(f"{name}: must be a number, got {v!r}")
    f = float(v)
    if not math.isfinite(f) or f < 0 or (f == 0 and not allow_zero):
        raise UserError(f"{name}: must be finite and {'>= 0' if allow_zero else 'positive'}, got {v!r}")
    return f


def estimator_report(
    trajectory: Trajectory | None = None,
    encoder_config: EncoderConfig | None = None,
    observer_config: ObserverConfig | None = None,
    dt: float = 1e-3,
    duration: float = 30.0,
    skip: float = 3.0,
    seed: int | None = 0,
    filter_tau: float = 0.015,
) -> EstimatorReport:
    """Compare the estimators on the true trajectory seen through the encoder.

    Parameters
    ----------
    trajectory : default :class:`PaperTrajectory` (eq 42, smooth start)
    encoder_config, observer_config : defaults :class:`EncoderConfig`, :class:`ObserverConfig`
    dt : control period (s)
    duration : run length (s)
    skip : start of the evaluation window (s), to leave out the start-up
    seed : encoder noise seed
    filter_tau : time constant of the filtered-difference baseline (s)
    """
    traj = trajectory if trajectory is not None else PaperTrajectory()
    enc_cfg = encoder_config if encoder_config is not None else EncoderConfig()
    obs_cfg = observer_config if observer_config is not None else ObserverConfig()
    dt = _check_pos("dt", dt)
    duration = _check_pos("duration", duration)
    skip = _check_pos("skip", skip, allow_zero=True)
    ticks = int(round(duration / dt))
    first = int(math.ceil(skip / dt - 1e-9))
    if first >= ticks - 1:
        raise UserError(f"skip: must be shorter than duration ({duration:g} s), got {skip:g}")
    n = traj.n
    t = np.arange(ticks) * dt
    truth = traj.sample(t)

    enc = Encoder(enc_cfg, n, seed)
    enc.reset(truth.q[0])
    noise = enc.draw_noise(ticks)
    y = np.empty((ticks, n))
    for k in range(ticks):
        encoder_read(truth.q[k], enc.params, noise[k], enc.buf, enc.head, enc.out)
        y[k] = enc.out

    estimators: list[Estimator] = [
        CascadedHGO(obs_cfg, n, dt),
        HighGainObserver(obs_cfg, n, dt),
        BackwardDifference(n, dt),
        FilteredDifference(n, dt, filter_tau),
    ]
    names = ("pan", "tilt") if n == 2 else tuple(f"joint{i}" for i in range(n))
    w = slice(first, ticks)
    rows = []
    for est_obj in estimators:
        est = run_estimator(est_obj, y)
        for j in range(n):
            v = _stats(est[w, 1, j], truth.qd[w, j], truth.qdd[w, j])
            a = _stats(est[w, 2, j], truth.qdd[w, j], truth.qddd[w, j])
            rows.append(EstimatorStats(est_obj.name, j, names[j], *v, *a))
    return EstimatorReport(
        dt=dt,
        duration=duration,
        skip=skip,
        seed=seed,
        encoder=enc_cfg,
        observer=obs_cfg,
        filter_tau=float(filter_tau),
        trajectory=type(traj).__name__,
        rows=rows,
    )


def _fmt(v: float, scale: float = 1.0) -> str:
    if not math.isfinite(v):
        return "-"
    x = v * scale
    return f"{x:.3g}" if abs(x) >= 1e-3 or x == 0 else f"{x:.2e}"


def _g(v: Any) -> str:
    if isinstance(v, (list, tuple, np.ndarray)):
        return "(" + ", ".join(f"{float(x):.4g}" for x in v) + ")"
    return f"{float(v):.4g}"


def format_report(report: EstimatorReport) -> str:
    """Aligned text table of an :class:`EstimatorReport` (rad/s, rad/s², lags in ms)."""
    e, o = report.encoder, report.observer
    head = [
        f"estimator report: {report.trajectory}, dt = {report.dt * 1e3:g} ms, "
        f"window {report.skip:g}-{report.duration:g} s, seed {report.seed}",
        f"encoder: {e.counts_per_rev} counts/rev ({e.resolution:.3g} rad), noise {e.noise_counts:g} counts, "
        f"latency {e.latency_samples} ticks",
        f"observer: beta = ({_g(o.beta1)}, {_g(o.beta2)}, {_g(o.beta3)}, {_g(o.beta4)}), "
        f"eps1 = {_g(o.eps1)} s, eps2 = {_g(o.eps2)} s; "
        f"filtered diff tau = {report.filter_tau:g} s",
        "lag = least-squares delay (positive = lags truth); resid = RMS error left after removing that delay",
        "",
    ]
    cols = [
        "estimator",
        "joint",
        "vel RMS [rad/s]",
        "vel max [rad/s]",
        "vel lag [ms]",
        "vel resid [rad/s]",
        "acc RMS [rad/s²]",
        "acc max [rad/s²]",
        "acc lag [ms]",
        "acc resid [rad/s²]",
    ]
    table = [cols]
    for r in report.rows:
        table.append(
            [
                LABELS.get(r.estimator, r.estimator),
                r.joint_name,
                _fmt(r.vel_rms),
                _fmt(r.vel_max),
                _fmt(r.vel_lag, 1e3),
                _fmt(r.vel_resid),
                _fmt(r.acc_rms),
                _fmt(r.acc_max),
                _fmt(r.acc_lag, 1e3),
                _fmt(r.acc_resid),
            ]
        )
    widths = [max(len(row[c]) for row in table) for c in range(len(cols))]
    lines = []
    for i, row in enumerate(table):
        cells = [row[0].ljust(widths[0]), row[1].ljust(widths[1])]
        cells += [row[c].rjust(widths[c]) for c in range(2, len(cols))]
        lines.append("  ".join(cells).rstrip())
        if i == 0:
            lines.append("  ".join("-" * wd for wd in widths))
    return "\n".join(head + lines)
