"""The shipped sweeps the docs quote, each task a ``sweep`` job (its row exactly as ``pantilt-mj sweep``
stores it): the contest's held-out table (docs/contest.md, docs/controllers.md, docs/when-afb-helps.md),
the model-error table (docs/controllers.md), the acceleration-source table (README.md,
docs/when-afb-helps.md), the disturbance-frequency tables (docs/when-afb-helps.md), the observer sweep's
tables and heatmap (docs/sweeps.md) and the seeds sweep's printed report and ratios (docs/sweeps.md,
docs/results.md). Reports are computed from the stored rows by the sweep's own report code
(:func:`pantilt_mj.sweep.report.report_of_rows`).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from ...analysis.stats import interval, log_ratios
from ...plant.model import JOINTS
from ...sweep.report import (PairedRows, fmt_ci, fmt_num, format_report, metric_label, render_pictures, report_of_rows,
                             sweep_manifest)
from ..tables import fenced, ratio_cell
from ..base import Experiment, Job, Results, evaluator, job
from ..jobs import job_inputs, scenario_table, shipped_sweep, sweep_jobs

__all__ = ["EXPERIMENTS", "sweep_report", "sweep_rows"]


def sweep_rows(res: Results, name: str) -> list[dict]:
    """The stored rows of experiment ``name``'s ``sweep`` jobs (each a sweep store's row, less its wall times), in
    the order a store reads them: by (point, seed, variant)."""
    return sorted((r["out"] for r in res.rows(name) if r["kind"] == "sweep"),
                  key=lambda r: (r["point"], r["seed"], r["variant"]))


def sweep_report(res: Results, name: str, ref: str) -> tuple[dict, PairedRows]:
    """The report (what ``report.json`` holds) of the shipped sweep ``ref`` from experiment ``name``'s stored
    rows, the sweep file named by its file name, and the rows as the report read them."""
    sw = shipped_sweep(ref)
    return report_of_rows(sweep_rows(res, name), sweep_manifest(sw, Path(ref).name))




# -- contest ---------------------------------------------------------------------------------------------------

def _render_contest(res: Results) -> dict[str, str]:
    """The held-out table of ``sweeps/contest.toml``: each variant's mean pan / tilt RMS e (deg), its paired
    ratio to the baseline with the 95 % interval, its mean pan RMS τ (N·m) and ratio, and n."""
    from ...scenario.schema import load_scenario

    rep, _rows = sweep_report(res, "contest", "contest.toml")
    sc = load_scenario(shipped_sweep("contest.toml").base_path)
    reads, base = {v: sc.reads_acceleration(v) for v in sc.variants}, rep["baseline"]
    out = ["| variant | reads q̂̈ | pan RMS e (°) | ratio [95 % CI] | tilt RMS e (°) | ratio [95 % CI] | "
           "pan RMS τ (N·m) | ratio | n |", "|---|---|---|---|---|---|---|---|---|"]
    first = rep["pairs"][next(iter(rep["pairs"]))][base]
    out.append(f"| {sc.variants[base].label or base} (the baseline) | {'yes' if reads[base] else 'no'} | "
               f"{first['pan_rms_e_deg']['mean_b']:.4f} | 1 | {first['tilt_rms_e_deg']['mean_b']:.4f} | 1 | "
               f"{first['pan_rms_tau']['mean_b']:.2f} | 1 | |")
    for a, by in rep["pairs"].items():
        e, t, tau = by[base]["pan_rms_e_deg"], by[base]["tilt_rms_e_deg"], by[base]["pan_rms_tau"]
        out.append(f"| {sc.variants[a].label or a} | {'yes' if reads[a] else 'no'} | {e['mean_a']:.4f} | "
                   f"{e['ratio']:.2f} {fmt_ci(e['ci'])} | {t['mean_a']:.4f} | {t['ratio']:.2f} "
                   f"{fmt_ci(t['ci'])} | {tau['mean_a']:.2f} | {tau['ratio']:.2f} | {e['n']} |")
    return {"contest": "\n".join(out)}


# -- model error -----------------------------------------------------------------------------------------------

def _render_model_error(res: Results) -> dict[str, str]:
    """Per variant of ``sweeps/model_error.toml``: its mean pan / tilt RMS e (deg) at each perturbation fraction
    and, at the largest, the paired ratio to its own error on the nominal plant (same seeds), 95 % interval."""
    rows = [r for r in sweep_rows(res, "model-error") if r["status"] == "completed"]
    fs = sorted({r["plant_perturbation"] for r in rows})
    variants = sorted(dict.fromkeys(r["variant"] for r in rows))  # a store's rows come sorted by variant
    by = {(r["variant"], r["plant_perturbation"], r["seed"]): r for r in rows}
    head = " | ".join(f"± {100 * f:.0f} %" for f in fs)
    out = [f"| variant | axis | RMS e (°) at {head} | ± {100 * fs[-1]:.0f} % / ± 0 % [95 % CI] |",
           "|---|---|" + "---|" * len(fs) + "---|"]
    for v in variants:
        for ax in JOINTS:
            col = f"{ax}_rms_e_deg"
            means = [np.mean([r[col] for (vv, f, _s), r in by.items() if vv == v and f == x]) for x in fs]
            seeds = sorted(s for (vv, f, s) in by if vv == v and f == fs[-1] and (v, fs[0], s) in by)
            iv = interval(log_ratios(np.array([by[(v, fs[-1], s)][col] for s in seeds]),
                                     np.array([by[(v, fs[0], s)][col] for s in seeds])))
            out.append(f"| {v if ax == 'pan' else ''} | {ax} | " + " | ".join(f"{m:.4f}" for m in means)
                       + f" | {ratio_cell(iv)} |")
    return {"model-error": "\n".join(out)}


# -- acceleration source ---------------------------------------------------------------------------------------

def _inertia_job() -> Job:
    """``pantilt-mj linear accel_sensor --variant afb``'s J + D_jj per axis (kg·m²)."""
    return job("linear/accel_sensor/afb", "sweeps.axis_inertia", scenario="accel_sensor.toml", variant="afb")


@evaluator("sweeps.axis_inertia")
def _axis_inertia(a: dict) -> dict:
    """Per axis, the inertia the linear report sees, J + D_jj (kg·m²), of scenario ``a["scenario"]``'s variant
    ``a["variant"]`` at its initial Ĵ (what ``pantilt-mj linear SCENARIO --variant V`` reports as J_total)."""
    from ...analysis.linear import report

    _t, sc = scenario_table(a["scenario"])
    axes = report(sc, a["variant"])["axes"]
    return {ax: axes[ax]["J_total_kgm2"] for ax in JOINTS}


def _accel_source_jobs() -> list[Job]:
    return [*sweep_jobs("accel_source.toml"), _inertia_job()]


def _render_accel_source(res: Results) -> dict[str, str]:
    """The printed law (with and without the Ĵ projection), no-AFB and the desired reading with q̂̈ from the CHGO
    and from the ideal sensor (``sweeps/accel_source.toml``'s rows): RMS e (deg), RMS τ and chatter τ (N·m) per
    axis, pan / tilt, and the final Ĵ over the axis inertia J + D_jj."""
    import json

    M = res.out("accel-source", _inertia_job()["id"])
    by = {(r["variant"], json.loads(r["sensing.acceleration"])): r for r in sweep_rows(res, "accel-source")}

    def pair(r: dict, metric: str, f: str = ".3f", scale: bool = False) -> str:
        v = [r[f"{ax}_{metric}"] / (M[ax] if scale else 1.0) if r[f"{ax}_{metric}"] is not None else None
             for ax in JOINTS]
        return "—" if None in v else " / ".join(format(x, f) for x in v)

    def line(src: str, what: str, r: dict) -> str:
        return (f"| {src} | {what} | {pair(r, 'rms_e_deg')} | {pair(r, 'rms_tau', '.2f')} "
                f"| {pair(r, 'chatter_tau', '.2f')} | {pair(r, 'J_hat', '.2f', True)} |")

    out = ["| q̂̈ from | variant | RMS e, deg | RMS τ, N·m | chatter τ, N·m | final Ĵ ÷ (J + D_jj) |",
           "|---|---|---|---|---|---|"]
    out += [line(src, what, by[(v, src)]) for src in ("observer", "sensor")
            for v, what in (("afb", "printed law"), ("afb_projected", "printed law, Ĵ ≤ 0.7"))]
    out += [line("either", what, by[(v, "observer")])
            for v, what in (("no_afb", "no AFB"), ("afb_desired", "desired-compensation reading"))]
    return {"accel-source": "\n".join(out)}


# -- disturbance frequency -------------------------------------------------------------------------------------

#: the variants of ``sweeps/disturbance_frequency.toml`` as its tables name them, in order
_FREQUENCY_VARIANTS = (("pd", "PD"), ("afb_classic", "PD + classic AFB"), ("no_afb", "hybrid, no AFB"),
                       ("afb_desired", "hybrid, AFB W(q̇d, q̈d)"), ("computed_torque", "computed torque"),
                       ("dob", "DOB"))


def _render_frequency(res: Results) -> dict[str, str]:
    """Per axis, each variant's disturbance-only RMS e (deg), its ratio over PD in brackets and its
    disturbance-only RMS τ (N·m), at each frequency (Hz) of ``sweeps/disturbance_frequency.toml``."""
    rows = sweep_rows(res, "disturbance-frequency")
    hz = sorted({r["disturbance_hz"] for r in rows})
    by = {(r["variant"], r["disturbance_hz"]): r for r in rows}
    out = []
    for ax in JOINTS:
        out += [f"| {ax} | " + " | ".join(f"{f:g} Hz" for f in hz) + " |", "| --- |" + " --- |" * len(hz)]
        for v, what in _FREQUENCY_VARIANTS:
            cells = []
            for f in hz:
                r, b = by[(v, f)], by[("pd", f)]
                e, tau = r[f"{ax}_disturbance_rms_e_deg"], r[f"{ax}_disturbance_rms_tau"]
                cells.append(f"{e:.4f} ({e / b[f'{ax}_disturbance_rms_e_deg']:.2f}) {tau:.2f}")
            out.append(f"| {what} | " + " | ".join(cells) + " |")
        out.append("")
    return {"disturbance-frequency": "\n".join(out).rstrip("\n")}


# -- the observer grid -----------------------------------------------------------------------------------------

def _render_observer(res: Results) -> dict[str, str]:
    """Two tables of ``sweeps/observer.toml``'s report: every metric of afb over no_afb, then the RMS-e ratio at
    each value of each swept key with both variants' pan means (keys by pan spread, largest first)."""
    a, b = "afb", "no_afb"
    rep, _rows = sweep_report(res, "sweep-observer", "observer.toml")
    out = [f"| {a} / {b} | n | method | ratio | 95 % CI | win | mean {a} | mean {b} |",
           "|---|---:|---|---:|---|---:|---:|---:|"]
    for m, x in rep["pairs"][a][b].items():
        label = metric_label(m).replace("|", "\\|")  # a pipe would end the Markdown cell
        out.append(f"| {label} | {x['n']} | {x['method']} | {fmt_num(x['ratio'])} | {fmt_ci(x['ci'])} | "
                   f"{fmt_num(x['win_rate'], 2)} | {fmt_num(x['mean_a'], 4)} {x['unit']} | {fmt_num(x['mean_b'], 4)} "
                   f"{x['unit']} |")
    keys = rep["sensitivity"][a][b]
    out += ["", f"| swept key (spread pan / tilt) | value | n | pan RMS e ratio | tilt | pan RMS e {a} / {b} |",
            "|---|---:|---:|---:|---:|---:|"]
    for k in sorted(keys, key=lambda k: -(keys[k]["pan_rms_e_deg"]["spread"] or 0)):
        pan, tilt = keys[k]["pan_rms_e_deg"], keys[k]["tilt_rms_e_deg"]
        for i, (lp, lt) in enumerate(zip(pan["levels"], tilt["levels"])):
            name = f"{k} ({fmt_num(pan['spread'])} / {fmt_num(tilt['spread'])})" if i == 0 else ""
            out.append(f"| {name} | {lp['value']:g} | {lp['n']} | {fmt_num(lp['ratio'])} | {fmt_num(lt['ratio'])} | "
                       f"{fmt_num(lp['mean_a'], 4)} / {fmt_num(lp['mean_b'], 4)} {lp['unit']} |")
    return {"sweep-observer": "\n".join(out)}


def _observer_figures(res: Results) -> dict[str, bytes]:
    """docs/sweep_observer.png: the report's heatmap of afb / no_afb over (eps1, eps2)."""
    rep, rows = sweep_report(res, "sweep-observer", "observer.toml")
    pictures = render_pictures(rep, rows)
    return {"docs/sweep_observer.png": pictures["heatmap_afb_over_no_afb_observer.eps1_observer.eps2.png"]}


# -- seeds -----------------------------------------------------------------------------------------------------

#: the seeds sweep's variants in docs/results.md's ratio table, in order
_SEED_RATIOS = (("afb_desired", "desired-compensation reading"), ("afb", "printed law"))


def _render_seeds(res: Results) -> dict[str, str]:
    """``pantilt-mj sweep seeds``'s printed report (the sweep file by its file name), and each named variant's
    ratio over the baseline with its 95 % interval and its wins on pan RMS e."""
    rep, _rows = sweep_report(res, "sweep-seeds", "seeds.toml")
    b = rep["baseline"]
    n = rep["pairs"][_SEED_RATIOS[0][0]][b]["pan_rms_e_deg"]["n"]
    out = [f"| variant ÷ {b}, {n} seeds | pan RMS e | tilt RMS e | pan RMS τ | lower pan RMS e |",
           "|---|---|---|---|---|"]

    def cell(x: dict) -> str:
        return f"{fmt_num(x['ratio'], 2)} [{fmt_num(x['ci'][0], 2)}, {fmt_num(x['ci'][1], 2)}]"

    for key, what in _SEED_RATIOS:
        c = rep["pairs"][key][b]
        e = c["pan_rms_e_deg"]
        out.append(f"| {what} | {cell(e)} | {cell(c['tilt_rms_e_deg'])} | {cell(c['pan_rms_tau'])} "
                   f"| {e['wins']} of {e['n']} |")
    return {"sweep-seeds": fenced(format_report(rep)), "sweep-seeds.ratios": "\n".join(out)}


def _case(j: Job) -> str:
    """A sweep job's verify stratum: its point and variant (every case before a second seed of one), else its
    kind."""
    a = j["args"]
    return f"{a['sweep']}:p{a['point']}:{a['variant']}" if j["kind"] == "sweep" else j["kind"]


def _shipped(name: str, ref: str, what: str, markers: tuple[str, ...], render: Callable[[Results], dict[str, str]],
             **kw: object) -> Experiment:
    """An experiment of every task of the shipped sweep ``ref``."""
    return Experiment(name, what, markers, lambda: sweep_jobs(ref), render,
                      inputs=lambda: job_inputs(sweep_jobs(ref)), stratum=_case, **kw)


EXPERIMENTS = [
    _shipped("contest", "contest.toml", "sweeps/contest.toml: the tuned contest's controllers on 16 held-out "
             "seeds, with and without the off-period torque", ("contest",), _render_contest),
    _shipped("model-error", "model_error.toml", "sweeps/model_error.toml: the contest's controllers at default "
             "gains as the plant moves 0-30 % from their model", ("model-error",), _render_model_error),
    Experiment("accel-source", "sweeps/accel_source.toml: q̂̈ from the CHGO and from an ideal sensor, with the axis "
               "inertia linear reports for accel_sensor.toml", ("accel-source",), _accel_source_jobs,
               _render_accel_source, inputs=lambda: job_inputs(_accel_source_jobs()), stratum=_case),
    _shipped("disturbance-frequency", "disturbance_frequency.toml", "sweeps/disturbance_frequency.toml: the "
             "torque sine at 2-20 Hz, classic AFB and the hybrid law against PD", ("disturbance-frequency",),
             _render_frequency),
    _shipped("sweep-observer", "observer.toml", "sweeps/observer.toml: the printed law over no-AFB across the "
             "CHGO's eps1, eps2 and Upsilon_J", ("sweep-observer",), _render_observer, figures=_observer_figures),
    _shipped("sweep-seeds", "seeds.toml", "sweeps/seeds.toml: paper.toml's variants over 32 seeds, encoder "
             "noise and ±10 % plants", ("sweep-seeds", "sweep-seeds.ratios"), _render_seeds),
]
