"""``pantilt-mj plant``'s report: the MJCF plant's parameters and the torque the eq (42) trajectory needs on it.

:func:`plant_report` gives the numbers (JSON-able), :func:`format_plant_report` the text ``plant`` prints.
"""

from __future__ import annotations

import numpy as np

__all__ = ["plant_report", "format_plant_report"]

#: (name, unit) of each parameter the report lists, in its order
PARAMETERS = (("m1", "kg"), ("m2", "kg"), ("l1", "m"), ("l2", "m"), ("J pan", "kg·m²"), ("J tilt", "kg·m²"),
              ("Fs pan", "N·m"), ("Fs tilt", "N·m"), ("Fv pan", "N·m·s/rad"), ("Fv tilt", "N·m·s/rad"),
              ("torque limit pan", "N·m"), ("torque limit tilt", "N·m"), ("timestep", "s"))


def plant_report(model: str | None = None, samples: int = 20000) -> dict[str, object]:
    """The plant read from ``model`` (an MJCF path; None: the shipped pan_tilt.xml) and the torque eq (42)
    needs on it by the analytic model over one steady period (the fifth, ``samples`` instants).

    Returns ``model`` (the path given, or None), ``pantilt_mj`` (the package version), ``parameters``
    (name → value in the unit of :data:`PARAMETERS`) and, per joint (pan, tilt) in N·m, ``rms_tau``,
    ``peak_tau`` and ``alpha`` (eq 18's bound, margin 1.5).
    """
    from .. import __version__
    from ..plant.dynamics import alpha_bounds, inverse_dynamics
    from ..plant.model import load_model, read_params, torque_limits
    from ..trajectory import PaperTrajectory

    m = load_model(model)
    p = read_params(m)
    traj = PaperTrajectory()
    T = traj.period
    s = traj.sample(4 * T + np.linspace(0.0, T, samples, endpoint=False))
    tau = inverse_dynamics(p, s.q, s.qd, s.qdd)
    lim = torque_limits(m)
    values = (p.m1, p.m2, p.l1, p.l2, p.J[0], p.J[1], p.Fs[0], p.Fs[1], p.Fv[0], p.Fv[1], lim[0], lim[1],
              m.opt.timestep)
    return {"model": model, "pantilt_mj": __version__,
            "parameters": {name: float(v) for (name, _), v in zip(PARAMETERS, values)},
            "rms_tau": [float(x) for x in np.sqrt(np.mean(tau**2, axis=0))],
            "peak_tau": [float(x) for x in np.max(np.abs(tau), axis=0)],
            "alpha": [float(x) for x in alpha_bounds(p, traj)]}


def format_plant_report(rep: dict[str, object]) -> str:
    """The text ``pantilt-mj plant`` prints for a :func:`plant_report`."""
    title = (f"Plant {rep['model']}" if rep["model"]
             else f"Plant pan_tilt.xml (the model shipped with pantilt-mj {rep['pantilt_mj']})")
    lines = [title]
    lines += [f"  {name:<18} {rep['parameters'][name]:>10.4g}  {unit}" for name, unit in PARAMETERS]
    rms, peak, a = rep["rms_tau"], rep["peak_tau"], rep["alpha"]
    lines += ["Torque the eq (42) trajectory needs on this plant (analytic model, one steady period):",
              f"  RMS  pan {rms[0]:.2f} N·m   tilt {rms[1]:.2f} N·m   (paper's runs: 7.49 and 2.00)",
              f"  peak pan {peak[0]:.2f} N·m   tilt {peak[1]:.2f} N·m",
              f"  alpha of eq (18), margin 1.5: pan {a[0]:.2f} N·m   tilt {a[1]:.2f} N·m"]
    return "\n".join(lines)
