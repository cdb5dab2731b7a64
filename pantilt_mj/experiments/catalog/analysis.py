"""The analyses the docs quote that are not runs of the loop (or not only): the linearised loop
(``pantilt-mj linear``: docs/linear.md, docs/results.md, docs/controllers.md, docs/when-afb-helps.md), the
estimator report (``pantilt-mj estimators`` and the CHGO's design grid: docs/sensing.md) and the plant's
parameters (``pantilt-mj plant``: models/README.md).

Job kinds (each a pure function of its args; one job per natural case):

- ``analysis.linear``: :func:`pantilt_mj.analysis.linear.report` of a shipped scenario's variant, as JSON
  (:func:`~pantilt_mj.analysis.linear.to_json`); args ``scenario``, ``variant`` and the report's
  ``z_norm``, ``J_hat`` (``"run"``: from a run of the variant), ``delay_ticks``;
- ``analysis.critical_J``: the critical Ĵ ÷ (J + D_jj) per axis (memory left out) with q̂̈ from
  ``acc_source``, and with ``exact_state`` the observer's matrices dropped too (q̂, q̂̇ exact: the model's
  figure, not a scenario's);
- ``analysis.estimators``: :func:`pantilt_mj.sensing.estimators.estimator_report` as
  :meth:`~pantilt_mj.sensing.estimators.EstimatorReport.to_dict` gives it; args ``encoder`` and
  ``observer`` (keyword dicts of their configs) and the report's ``duration``, ``skip``, ``seed`` (s, s, -);
- ``analysis.plant``: :func:`pantilt_mj.analysis.plant_report.plant_report` of the shipped model.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

from ...analysis.plant_report import format_plant_report
from ...sensing.estimators import EstimatorReport, format_report
from ...sweep.report import fmt_num
from ..tables import fenced
from ..base import Experiment, Job, Results, evaluator, job
from ..jobs import job_inputs, scenario_table

AXES = ("pan", "tilt")




def _by_id(j: Job) -> str:
    """Verify's stratum of a job that is its own case: its id."""
    return j["id"]


# -- the linearised loop -----------------------------------------------------------------------------------
@evaluator("analysis.linear")
def _linear(a: dict) -> dict:
    from ...analysis.linear import report, to_json

    _t, sc = scenario_table(a["scenario"])
    return to_json(report(sc, a["variant"], a.get("z_norm", 0.0), a.get("J_hat"), a.get("delay_ticks")))


def linear_job(id: str, scenario: str, variant: str, **kw: object) -> Job:
    """An ``analysis.linear`` job (``kw``: ``z_norm``, ``J_hat``, ``delay_ticks`` of the report)."""
    return job(id, "analysis.linear", scenario=scenario, variant=variant, **kw)


#: paper.toml's operating points: id → (variant, the report's options); Ĵ = phi0 and ‖Z‖0 = 0 unless named
LINEAR_POINTS: dict[str, tuple[str, dict]] = {
    "afb": ("afb", {}), "afb_run": ("afb", {"z_norm": "run", "J_hat": "run"}), "no_afb": ("no_afb", {}),
    "afb_desired": ("afb_desired", {}), "afb_delay1": ("afb", {"delay_ticks": 1}),
    "afb_delay2": ("afb", {"delay_ticks": 2}), "afb_z5": ("afb", {"z_norm": 5.0}),
    "afb_z10": ("afb", {"z_norm": 10.0})}


def _linear_jobs() -> list[Job]:
    return [linear_job(k, "paper.toml", v, **kw) for k, (v, kw) in LINEAR_POINTS.items()]


def _linear_table(rep: dict[str, dict]) -> str:
    """docs/linear.md's table: each variant at Ĵ = 0, the printed law also at its run's final Ĵ and RMS ‖Z‖
    (inertias kg·m², frequencies Hz)."""
    run = rep["afb_run"]
    J = " / ".join(f"{x:.3f}" for x in run["run"]["J_hat_final_kgm2"])
    rows = (("afb", "afb, Ĵ = 0, ‖Z‖ = 0"),
            ("afb_run", f"afb at its run: Ĵ = {J}, ‖Z‖ = {run['z_norm']:.2f} "
                        f"(κδ² = {run['axes']['pan']['robust_gain']:.0f})"),
            ("no_afb", "no_afb (Ĵ not in the loop; K2 = 0)"), ("afb_desired", "afb_desired (Ĵ q̈_d is feedforward)"))
    out = ["| variant, operating point | axis | J + D_jj kg·m² | critical Ĵ kg·m² (fraction) | learning gain peak "
           "| sensitivity peak | least-damped pole |", "| --- | --- | --- | --- | --- | --- | --- |"]
    for key, what in rows:
        for ax, a in rep[key]["axes"].items():
            total = (f"{a['J_motor_kgm2']:g} + {a['D_jj_kgm2']:.3g} = {a['J_total_kgm2']:.3f}" if key == "afb"
                     else f"{a['J_total_kgm2']:.3f}")
            crit = "—" if a["J_crit_kgm2"] is None else f"{a['J_crit_kgm2']:.3f} ({a['J_crit_fraction']:.3f})"
            ld = a["least_damped"]
            out.append(f"| {what if ax == 'pan' else ''} | {ax} | {total} | {crit} | {a['learning_gain_peak']:.3f} at "
                       f"{a['learning_gain_peak_hz']:.1f} Hz | {a['sensitivity_peak']:.3f} | {ld['freq_hz']:.2f} Hz, "
                       f"ζ {ld['damping']:.2f} |")
    return "\n".join(out)


def _linear_short(rep: dict[str, dict]) -> str:
    """docs/results.md's short form: the printed law at Ĵ = 0, per axis."""
    out = ["| axis | critical Ĵ / (J + D_jj) | learning gain per period, peak | sensitivity peak |",
           "|---|---|---|---|"]
    out += [f"| {ax} | {a['J_crit_fraction']:.3f} ({a['J_crit_kgm2']:.2f} of {a['J_total_kgm2']:.2f} kg·m²) | "
            f"{a['learning_gain_peak']:.2f} at {a['learning_gain_peak_hz']:.1f} Hz | {a['sensitivity_peak']:.2f} |"
            for ax, a in rep["afb"]["axes"].items()]
    return "\n".join(out)


def _linear_points(rep: dict[str, dict]) -> str:
    """The printed law's critical fraction, learning-gain peak and stability at Ĵ = 0 with a computation delay
    and at larger ‖Z‖0."""
    rows = (("afb", "as above (no delay, ‖Z‖0 = 0)"), ("afb_delay1", "one tick of delay (`--delay-ticks 1`)"),
            ("afb_delay2", "two ticks (`--delay-ticks 2`)"), ("afb_z5", "‖Z‖0 = 5 (`--z-norm 5`)"),
            ("afb_z10", "‖Z‖0 = 10 (`--z-norm 10`)"))
    out = ["| printed law at Ĵ = 0 | critical fraction pan / tilt | learning gain peak pan / tilt | "
           "stable at Ĵ = 0 pan / tilt |", "|---|---|---|---|"]
    for key, what in rows:
        a = rep[key]["axes"].values()
        out.append(f"| {what} | " + " / ".join(fmt_num(x["J_crit_fraction"]) for x in a) + " | "
                   + " / ".join(fmt_num(x["learning_gain_peak"]) for x in a) + " | "
                   + " / ".join("yes" if x["stable"] else "no" for x in a) + " |")
    return "\n".join(out)


def _render_linear(res: Results) -> dict[str, str]:
    rep = res.by_id("linear")
    return {"linear": _linear_table(rep), "linear.short": _linear_short(rep), "linear.points": _linear_points(rep)}


def _baselines_jobs() -> list[Job]:
    _t, sc = scenario_table("baselines.toml")
    return [linear_job(v, "baselines.toml", v) for v in sc.variants]


def _render_baselines_linear(res: Results) -> dict[str, str]:
    """Every variant of baselines.toml at Ĵ = phi0, ‖Z‖0 = 0: per axis its feedback gains (N·m/rad,
    N·m·s/rad), least-damped pole (Hz, ζ), spectral radius and sensitivity peak."""
    def cells(a: dict) -> list[str]:
        g, ld = a["feedback_gains"], a["least_damped"]
        peak = ("unstable" if a["sensitivity_peak"] is None
                else f"{a['sensitivity_peak']:.2f} at {a['sensitivity_peak_hz']:.1f} Hz")
        return [f"{g['e']:.0f}, {g['ed']:.1f}", f"{ld['freq_hz']:.2f}, {ld['damping']:.3f}",
                f"{a['spectral_radius']:.5f}", peak]

    head = ("c_e, c_ė (N·m/rad, N·m·s/rad)", "least-damped pole (Hz, ζ)", "max abs z", "sensitivity peak")
    out = ["| variant | kind | " + " | ".join(f"{ax} {h}" for ax in AXES for h in head) + " |",
           "|---|---|" + "---|" * 2 * len(head)]
    for j in _baselines_jobs():
        r = res.out("baselines-linear", j["id"])
        out.append(f"| {j['id']} | {r['controller']} | " + " | ".join(c for a in r["axes"].values() for c in cells(a))
                   + " |")
    return {"baselines-linear": "\n".join(out)}


@evaluator("analysis.critical_J")
def _critical(a: dict) -> dict:
    from ...analysis.linear import axis_loops, critical_J

    _t, sc = scenario_table(a["scenario"])
    exact = {"Ad": None, "Bd": None} if a.get("exact_state") else {}
    out = {}
    for ax in axis_loops(sc, a["variant"], 0.0):
        J = critical_J(replace(ax, acc_source=a["acc_source"], **exact), upto=a["upto"])
        out[ax.name] = None if J is None else J / ax.M
    return out


#: the critical Ĵ rows of accel_sensor.toml's printed law: id → (label, acceleration source, q̂ and q̂̇ exact)
CRITICAL_ROWS = {"observer": ("the CHGO's q̂̈ (ε2 = 15 ms)", "observer", False),
                 "sensor": ("the ideal sensor's (one tick)", "sensor", False),
                 "sensor/exact": ("the ideal sensor's, q̂ and q̂̇ exact too (model only)", "sensor", True)}


def _critical_jobs() -> list[Job]:
    return [job(k, "analysis.critical_J", scenario="accel_sensor.toml", variant="afb", acc_source=src,
                exact_state=exact, upto=3.0) for k, (_, src, exact) in CRITICAL_ROWS.items()]


def _render_critical(res: Results) -> dict[str, str]:
    """The critical Ĵ ÷ (J + D_jj) of the printed law for each acceleration source, per axis."""
    out = ["| q̂̈ from | pan | tilt |", "|---|---|---|"]
    for k, (what, _, _) in CRITICAL_ROWS.items():
        f = res.out("accel-critical", k)
        out.append(f"| {what} | " + " | ".join(f"{f[ax]:.3f}" for ax in AXES) + " |")
    return {"accel-critical": "\n".join(out)}


# -- the estimator report ----------------------------------------------------------------------------------
@evaluator("analysis.estimators")
def _estimators(a: dict) -> dict:
    from ...sensing.encoder import EncoderConfig
    from ...sensing.estimators import estimator_report
    from ...sensing.observer import ObserverConfig

    kw = {k: a[k] for k in ("duration", "skip", "seed") if k in a}
    return estimator_report(encoder_config=EncoderConfig(**a.get("encoder", {})),
                            observer_config=ObserverConfig(**a.get("observer", {})), **kw).to_dict()


def _estimator_jobs(noise_counts: float) -> list[Job]:
    """``pantilt-mj estimators --noise-counts C``'s report (the other options at their defaults)."""
    return [job(f"noise={noise_counts:g}", "analysis.estimators", encoder={"noise_counts": noise_counts})]


def _render_estimators(name: str) -> Callable[[Results], dict[str, str]]:
    """The fenced report of the stored estimator report of experiment ``name`` (its one row)."""
    def render(res: Results) -> dict[str, str]:
        (row,) = res.rows(name)
        return {name: fenced(format_report(EstimatorReport.from_dict(row["out"])))}
    return render


#: the CHGO's design grid: (β1 = β3 as the table writes it, ε1 ms, ε2 ms); the default is (1.41, 5, 15)
CHGO_GRID = ((2, 4, 6), (2, 4, 10), (2, 4, 15), (2, 5, 15), (1.41, 4, 10), (1.41, 5, 10), (1.41, 3, 15),
             (1.41, 5, 15), (1.41, 6, 15), (1.41, 8, 20))
CHGO_DEFAULT = (1.41, 5, 15)


def _chgo_id(b: float, e1: int, e2: int) -> str:
    return f"beta={b:g}/eps1={e1}/eps2={e2}"


def _chgo_jobs() -> list[Job]:
    """The report on the default encoder, 3-30 s, at each grid point (1.41 stands for √2)."""
    jobs = []
    for b, e1, e2 in CHGO_GRID:
        beta = 2 ** 0.5 if b == 1.41 else float(b)
        jobs.append(job(_chgo_id(b, e1, e2), "analysis.estimators", duration=30.0, skip=3.0,
                        observer={"beta1": beta, "beta3": beta, "eps1": e1 / 1e3, "eps2": e2 / 1e3}))
    return jobs


def _render_chgo(res: Results) -> dict[str, str]:
    """The pan row of the CHGO at each grid point: velocity and acceleration RMS error (rad/s, rad/s²), lag
    (ms) and residual; the default in bold."""
    out = ["| β1 = β3 | ε1 [ms] | ε2 [ms] | vel RMS [rad/s] | vel lag [ms] | acc RMS [rad/s²] | acc resid [rad/s²] "
           "| acc lag [ms] |", "|---|---|---|---|---|---|---|---|"]
    for b, e1, e2 in CHGO_GRID:
        r = EstimatorReport.from_dict(res.out("chgo-design", _chgo_id(b, e1, e2))).get("chgo", 0)
        cells = [f"{b:g}", f"{e1}", f"{e2}", f"{r.vel_rms:.4f}", f"{r.vel_lag * 1e3:.1f}", f"{r.acc_rms:.3f}",
                 f"{r.acc_resid:.3f}", f"{r.acc_lag * 1e3:.1f}"]
        bold = (b, e1, e2) == CHGO_DEFAULT
        out.append("| " + " | ".join(f"**{c}**" if bold else c for c in cells) + " |")
    return {"chgo-design": "\n".join(out)}


# -- the plant ----------------------------------------------------------------------------------------------
@evaluator("analysis.plant")
def _plant(a: dict) -> dict:
    from ...analysis.plant_report import plant_report

    return plant_report(a.get("model"))


def _render_plant(res: Results) -> dict[str, str]:
    (row,) = res.rows("plant")
    return {"plant": fenced(format_plant_report(row["out"]))}


EXPERIMENTS = [
    Experiment("linear", "pantilt-mj linear on paper.toml's variants at Ĵ = phi0, ‖Z‖0 = 0, and the printed law at "
               "its run, with one and two ticks of delay and at ‖Z‖0 = 5 and 10",
               ("linear", "linear.short", "linear.points"), _linear_jobs, _render_linear,
               inputs=lambda: job_inputs(_linear_jobs()), stratum=_by_id),
    Experiment("accel-critical", "the critical Ĵ of accel_sensor.toml's printed law with q̂̈ from the CHGO, from "
               "the ideal sensor, and from the sensor with q̂ and q̂̇ exact", ("accel-critical",), _critical_jobs,
               _render_critical, inputs=lambda: job_inputs(_critical_jobs()), stratum=_by_id),
    Experiment("baselines-linear", "pantilt-mj linear on every variant of baselines.toml at its default gains",
               ("baselines-linear",), _baselines_jobs, _render_baselines_linear,
               inputs=lambda: job_inputs(_baselines_jobs()), stratum=_by_id),
    Experiment("estimators", "pantilt-mj estimators: the CHGO against differences on eq (42), default encoder",
               ("estimators",), lambda: _estimator_jobs(0.0), _render_estimators("estimators")),
    Experiment("estimators-noisy", "pantilt-mj estimators --noise-counts 1", ("estimators-noisy",),
               lambda: _estimator_jobs(1.0), _render_estimators("estimators-noisy")),
    Experiment("chgo-design", "the estimator report's CHGO pan row at each (β1 = β3, ε1, ε2) of the design grid",
               ("chgo-design",), _chgo_jobs, _render_chgo, stratum=_by_id),
    Experiment("plant", "pantilt-mj plant: the shipped model's parameters and the torque eq (42) needs",
               ("plant",), lambda: [job("pan_tilt.xml", "analysis.plant")], _render_plant),
]
