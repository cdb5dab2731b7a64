"""The disturbance-to-error gain |e/d|(f) of the nonlinear loop, measured, beside the linear prediction.

What ``pantilt-mj sensitivity`` reports. For each frequency f the scenario's own torque disturbances are
replaced by a sine d = A sin(2π f t) on every axis at once (the two axes' own loops; the coupling is
small and the prediction leaves it out), the variant is run, and so is its undisturbed twin (the same
scenario, seed and variant with no torque events, once for all frequencies). The paired difference
Δe = e_with − e_without = q_without − q_with (rad) over the steady part (the run's second half, cut to
whole cycles of f) is fitted by least squares with a sin + b cos + c; the measured response is
H = (a + jb)/A: gain |H| (rad per N·m) and phase ∠H (deg; e = |H| A sin(2π f t + ∠H)).

The prediction is :func:`pantilt_mj.analysis.linear.disturbance_response` of the same kind's linear
model (every built-in kind, :data:`pantilt_mj.control.base.KINDS`; ``None`` for a user's controller), at
Ĵ = the disturbed run's mean Ĵ over the window (AFB with the measured regressor; elsewhere Ĵ is not in
the loop) and, for the hybrid law, κδ² at the twin's RMS ‖Z‖ (``linear --z-norm run``). With the
learning memory replaying (the hybrid law) the prediction is the steady state over many periods.
"""

from __future__ import annotations

import io
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..errors import UserError
from ..output.files import atomic_write_bytes
from ..plant.model import JOINTS

__all__ = ["DEFAULT_FREQS", "sine_scenario", "fit_sine", "measure", "format_sensitivity", "write_png",
           "parse_freqs"]

#: Hz: the frequencies measured by default (the disturbance bands of docs/when-afb-helps.md)
DEFAULT_FREQS = (2.0, 4.0, 6.0, 10.0, 20.0)


def sine_scenario(sc, hz: float, amplitude: float):  # noqa: ANN001, ANN201 - Scenario in, Scenario out
    """``sc`` with its torque disturbances replaced by a sine of ``amplitude`` N·m at ``hz`` on every axis."""
    from ..sim.events import TorqueSine, without_disturbances

    sines = [TorqueSine.model_validate({"kind": "torque_sine", "joint": j, "at": 0.0, "amplitude": amplitude,
                                        "frequency": hz}) for j in JOINTS]
    return sc.model_copy(update={"events": [*without_disturbances(sc.events), *sines]})


def fit_sine(t: np.ndarray, x: np.ndarray, hz: float) -> complex:
    """The phasor a + jb of x ≈ a sin(2π f t) + b cos(2π f t) + c (least squares; t in s)."""
    w = 2.0 * np.pi * hz * t
    A = np.stack([np.sin(w), np.cos(w), np.ones_like(t)], axis=1)
    (a, b, _), *_ = np.linalg.lstsq(A, x, rcond=None)
    return complex(a, b)


def _window(t: np.ndarray, hz: float) -> np.ndarray:
    """Selector of the last whole cycles of ``hz`` within the run's second half (at least one cycle)."""
    span = t[-1] + (t[1] - t[0]) if len(t) > 1 else 0.0
    cycles = math.floor(0.5 * span * hz + 1e-9)
    if cycles < 1:
        raise UserError(f"--duration: {span:g} s holds less than two cycles of {hz:g} Hz (the second half "
                        "of the run is measured)")
    return t >= span - cycles / hz - 1e-9


def measure(sc, variant: str, freqs: Sequence[float] = DEFAULT_FREQS, amplitude: float = 1.0,  # noqa: ANN001
            duration: float | None = None) -> dict[str, object]:
    """The measured and predicted e/d of every axis of ``variant`` at ``freqs`` (Hz); JSON-ready.

    ``duration``: each run's length (default the scenario's). Returns ``axes.<ax>.points``, one
    ``{hz, measured_gain, predicted_gain, measured_phase_deg, predicted_phase_deg}`` per frequency
    (gains in rad per N·m; measured None where the run did not complete, predicted None where the
    linear model does not cover the kind or its loop is unstable), and ``_plot`` (not JSON).
    """
    from ..control.base import KINDS
    from ..runner import run_variant
    from ..sim.events import without_disturbances
    from . import linear

    if variant not in sc.variants:
        raise UserError(f"--variant: {variant!r} is not in {sc.path} (has {', '.join(sc.variants)})")
    if not (math.isfinite(amplitude) and amplitude > 0):
        raise UserError(f"--amplitude: must be a positive number of N·m, got {amplitude!r}")
    nyq = 0.5 * sc.simulation.control_rate
    for f in freqs:
        if not 0 < f < nyq:
            raise UserError(f"--freqs: each must lie in (0, {nyq:g}) Hz (half the control rate), got {f:g}")
    kind = sc.controller_for(variant).kind
    twin = run_variant(sc.model_copy(update={"events": without_disturbances(sc.events)}), variant,
                       duration=duration, paired=False)
    base = twin.record
    hybrid = kind in ("hybrid", "repetitive")
    z0 = linear.z_norm_rms(base, bool(sc.variants[variant].afb)) if hybrid else 0.0
    loops = linear.axis_loops(sc, variant, z0) if kind in KINDS else None
    axes: dict[str, dict[str, object]] = {ax: {"points": []} for ax in JOINTS}
    J_used = np.zeros(len(JOINTS))
    for f in freqs:
        vr = run_variant(sine_scenario(sc, f, amplitude), variant, duration=duration, paired=False)
        rec = vr.record
        k = min(rec.size, base.size)
        ok = vr.metrics["status"] == "completed" and twin.metrics["status"] == "completed"
        t = rec.t[:k]
        sel = _window(t, f) if ok else None
        for j, ax in enumerate(JOINTS):
            H = fit_sine(t[sel], base["q"][:k][sel, j] - rec["q"][:k][sel, j], f) / amplitude if ok else None
            pred = None
            if loops is not None:
                lp = loops[j]
                J = float(np.mean(rec["J_hat"][:k][sel, j])) if lp.acc_feedback and ok else 0.0
                J_used[j] = J
                if linear.spectral_radius(lp, J) < 1.0:
                    pred = complex(linear.disturbance_response(lp, J, np.array([f]))[0])
            axes[ax]["points"].append({
                "hz": float(f),
                "measured_gain": None if H is None else abs(H),
                "predicted_gain": None if pred is None else abs(pred),
                "measured_phase_deg": None if H is None else math.degrees(np.angle(H)),
                "predicted_phase_deg": None if pred is None else math.degrees(np.angle(pred)),
            })
    curve = None
    if loops is not None:
        fc = np.geomspace(min(freqs) / 2, min(max(freqs) * 2, nyq * (1 - 1e-6)), 300)
        curve = {"freqs": fc, "H": {ax: linear.disturbance_response(lp, float(J), fc)
                                    for ax, lp, J in zip(JOINTS, loops, J_used)}}
    return {"scenario": sc.name, "variant": variant, "controller": kind, "amplitude_nm": amplitude,
            "duration_s": twin.metrics["t_end"], "twin_status": twin.metrics["status"],
            "predicted_by": "linear" if loops is not None else None, "z_norm": z0,
            "J_hat_kgm2": [float(x) for x in J_used], "gain_unit": "rad per N·m", "axes": axes, "_plot": curve}


def format_sensitivity(res: dict[str, object]) -> str:
    """The printed table: per axis and frequency, measured and predicted gain (deg per N·m) and phase."""
    lines = [f"Disturbance-to-error gain of {res['scenario']} [{res['variant']}] ({res['controller']}): a "
             f"{res['amplitude_nm']:g} N·m sine on every axis, {res['duration_s']:.3g} s per run, the run less "
             f"its undisturbed twin over the second half; predicted: "
             + ("pantilt-mj linear's model" if res["predicted_by"] else "none (kind not modelled by linear)")]

    def cell(x: float | None, scale: float = 1.0, fmt: str = ".4g") -> str:
        return "n/a" if x is None else format(x * scale, fmt)

    d = math.degrees(1.0)
    for ax, a in res["axes"].items():
        lines.append(f"  {ax}:   Hz   measured deg/(N·m)  predicted deg/(N·m)  measured/predicted  "
                     "phase measured  predicted")
        for p in a["points"]:
            ratio = (None if p["measured_gain"] is None or not p["predicted_gain"]
                     else p["measured_gain"] / p["predicted_gain"])
            lines.append(f"        {p['hz']:>5g}  {cell(p['measured_gain'], d):>18}  {cell(p['predicted_gain'], d):>19}"
                         f"  {cell(ratio, fmt='.3f'):>18}  {cell(p['measured_phase_deg'], fmt='.1f'):>14}"
                         f"  {cell(p['predicted_phase_deg'], fmt='.1f'):>9}")
    return "\n".join(lines)


def write_png(res: dict[str, object], path: Path) -> None:
    """Per axis: |e/d| (deg per N·m) and phase against frequency, measured points and the predicted curve."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 7), layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.subplots(2, len(res["axes"]), squeeze=False)
    d = math.degrees(1.0)
    curve = res["_plot"]
    for col, (ax, a) in enumerate(res["axes"].items()):
        pts = [p for p in a["points"] if p["measured_gain"] is not None]
        g, ph = grid[0, col], grid[1, col]
        if curve is not None:
            H = curve["H"][ax]
            g.loglog(curve["freqs"], np.abs(H) * d, color="C0", label="predicted (pantilt-mj linear)")
            ph.semilogx(curve["freqs"], np.degrees(np.angle(H)), color="C0")
        g.loglog([p["hz"] for p in pts], [p["measured_gain"] * d for p in pts], "o", color="C3",
                 label="measured (nonlinear loop)")
        ph.semilogx([p["hz"] for p in pts], [p["measured_phase_deg"] for p in pts], "o", color="C3")
        g.set(title=f"{ax}: |e/d|", ylabel="deg per N·m")
        ph.set(xlabel="frequency (Hz)", ylabel="phase (deg)")
        g.legend(fontsize=8)
    fig.suptitle(f"{res['scenario']} [{res['variant']}]: disturbance-to-error gain")
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    atomic_write_bytes(path, buf.getvalue())


def parse_freqs(text: str) -> list[float]:
    """``--freqs``: comma-separated positive numbers of Hz."""
    try:
        v = [float(x) for x in text.split(",")]
    except ValueError:
        v = []
    if not v or not all(math.isfinite(x) and x > 0 for x in v):
        raise UserError(f"--freqs: must be comma-separated positive numbers of Hz, e.g. 2,6,20, got {text!r}")
    return v
