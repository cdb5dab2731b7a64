"""When does acceleration feedback help (docs/when-afb-helps.md, the README's short form): the tuned contestants
on conditions no tune saw, on held-out seeds, each seed's plant drawn off the model.

- ``when``: each condition of :data:`WHEN` (scenarios/when/NAME.toml), every variant with ``_tuned`` in its name
  (the tuned contestants and the K_a = 0 ablation) on each seed of :data:`WHEN_SEEDS`, the plant drawn within
  ± :data:`PERTURBATION` from the seed (as a sweep's ``plant_perturbation`` draws it: every variant of a seed
  meets the same plant), judged against the tuned hybrid law without AFB (:data:`BASELINE`);
- ``tuned-on``: the same on the disturbance tunes of :data:`TUNED_ON` (scenarios/tuned/NAME.toml);
- ``sensor-bandwidth``: the shipped sweep ``sweeps/sensor_bandwidth.toml`` (the 6 Hz tunes with q̂̈ from a sensor).

A ratio is the paired geometric mean of a metric of one variant over another's on the same seeds, with its 95 %
interval (:func:`pantilt_mj.analysis.stats.interval`, Student-t on the log-ratios at these n).
"""

from __future__ import annotations

import numpy as np

from ...analysis.stats import Interval, interval, log_ratios
from ..tables import ratio_cell
from ..base import Experiment, Job, Results
from ..jobs import job_inputs, run_job, scenario_table, sweep_jobs

__all__ = ["WHEN", "WHEN_SEEDS", "README_WHEN", "TUNED_ON", "PERTURBATION", "BASELINE", "condition_jobs",
           "ratio", "best", "EXPERIMENTS"]

#: the conditions of docs/when-afb-helps.md's "Tuned at equal torque", in order: (scenarios/when/NAME.toml, what)
WHEN: tuple[tuple[str, str], ...] = (
    ("nominal", "nominal tracking"), ("offperiod", "off-period torque, 0.43 Hz"),
    ("sine_2hz", "torque sine, 2 Hz"), ("sine_6hz", "torque sine, 6 Hz"),
    ("sine_20hz", "torque sine, 20 Hz"), ("broadband", "broadband torque, ≤ 20 Hz"),
    ("step_train", "torque step train"), ("inertia_step", "motor inertia step × 1.5"),
    ("compliance", "compliant drive (20 / 60 Hz)"), ("sensor", "ideal acceleration sensor"),
    ("sensor_mems", "MEMS acceleration sensor"), ("delay", "computation delay, 2 ticks"))
#: the held-out seeds (the tunes used seeds 0-3)
WHEN_SEEDS: tuple[int, ...] = tuple(range(100, 108))
#: the README's five conditions (chosen before the runs: no disturbance, a slow and a fast sine, broadband, a sensor)
README_WHEN: tuple[str, ...] = ("nominal", "sine_2hz", "sine_20hz", "broadband", "sensor")
#: the conditions tuned on (scenarios/tuned/NAME.toml, docs/when-afb-helps.md "Tuned on the disturbance"), in order
TUNED_ON: tuple[tuple[str, str], ...] = (
    ("broadband", "broadband torque, ≤ 20 Hz"), ("sine_6hz", "torque sine, 6 Hz"),
    ("offperiod", "off-period torque, 0.43 Hz"))
#: each plant parameter drawn within ± this fraction of the model's, from the run's seed
PERTURBATION = 0.1
#: the variant every ratio is over: the tuned hybrid law without AFB
BASELINE = "no_afb_tuned"
#: the shipped sweep of the 6 Hz tunes with q̂̈ from a sensor (sweeps/)
SENSOR_BANDWIDTH = "sensor_bandwidth.toml"

Rows = dict[tuple[str, int], dict]  # (variant, seed) -> a stored out (status, metric columns)


def _ref(folder: str, name: str) -> str:
    return f"{folder}/{name}.toml"


def _tuned(folder: str, name: str) -> list[str]:
    """The condition's variants with ``_tuned`` in their name, in the scenario's order."""
    _t, sc = scenario_table(_ref(folder, name))
    return [v for v in sc.variants if "_tuned" in v]


def condition_jobs(folder: str, conds: tuple[tuple[str, str], ...]) -> list[Job]:
    """One ``run`` job per condition, seed and tuned variant (in a sweep's order: seed, then variant), the plant
    drawn from the seed: id ``NAME/VARIANT/sSEED``."""
    return [run_job(f"{name}/{v}/s{s}", _ref(folder, name), v, seed=s, perturbation=PERTURBATION)
            for name, _ in conds for s in WHEN_SEEDS for v in _tuned(folder, name)]


def ratio(rows: Rows, a: str, b: str, col: str) -> Interval:
    """The paired geometric-mean ratio a / b of ``col`` over the held-out seeds where both completed, with its
    95 % interval."""
    ok = [s for s in WHEN_SEEDS if rows[(a, s)]["status"] == rows[(b, s)]["status"] == "completed"]
    return interval(log_ratios(np.array([rows[(a, s)][col] for s in ok]), np.array([rows[(b, s)][col] for s in ok])))



def best(rows: Rows, variants: list[str], col: str) -> str:
    """The variant with the lowest geometric-mean ratio of ``col`` to the baseline (the baseline itself: 1)."""
    return min(variants, key=lambda v: ratio(rows, v, BASELINE, col).ratio)


class _Condition:
    """One condition's stored rows: its variants (scenario order), rows by (variant, seed), whether it has a
    disturbance (the metrics' disturbance block) and which variants read q̂̈."""

    def __init__(self, res: Results, experiment: str, folder: str, name: str) -> None:
        _t, sc = scenario_table(_ref(folder, name))
        out = res.by_id(experiment)
        self.variants = [v for v in sc.variants if "_tuned" in v]
        self.rows: Rows = {(v, s): out[f"{name}/{v}/s{s}"] for v in self.variants for s in WHEN_SEEDS}
        self.disturbed = any(r.get("pan_disturbance_rms_e_deg") is not None for r in self.rows.values())
        self.reads = {v: sc.reads_acceleration(v) for v in sc.variants}


def _lines(res: Results, experiment: str, folder: str, conds: tuple[tuple[str, str], ...],
           total: bool = False) -> list[dict]:
    """Per condition of ``conds`` and axis: its name and label, the metric, the best controller that reads q̂̈
    (``a``) and the best that does not (``b``, the tuned no-AFB law among them), each one's ratio cell over the
    tuned no-AFB law, a / b, and the tuned classic AFB over itself with K_a = 0. The metric: the disturbance's
    own RMS e where the condition has one (``total``: the whole RMS e, what a tune minimises), else RMS e."""
    lines = []
    for name, what in conds:
        c = _Condition(res, experiment, folder, name)
        dist = c.disturbed and not total
        for ax in ("pan", "tilt"):
            col = f"{ax}_{'disturbance_rms_e_deg' if dist else 'rms_e_deg'}"
            a = best(c.rows, [v for v in c.variants if c.reads[v]], col)
            b = best(c.rows, [v for v in c.variants if not c.reads[v]], col)
            lines.append({"name": name, "what": what, "axis": ax, "metric": "disturbance RMS e" if dist else "RMS e",
                          "a": a, "b": b, "a_cell": ratio_cell(ratio(c.rows, a, BASELINE, col)),
                          "b_cell": ratio_cell(ratio(c.rows, b, BASELINE, col)),
                          "duel": ratio_cell(ratio(c.rows, a, b, col)),
                          "piece": ratio_cell(ratio(c.rows, "afb_classic_tuned", "afb_classic_tuned_ka0", col))})
    return lines


def _summary(lines: list[dict]) -> str:
    """One line per condition and axis: the best controller that reads q̂̈ and the best that does not (ratios to
    the tuned hybrid law without AFB), the first over the second, and the tuned classic AFB over itself with
    K_a = 0 (the acceleration feedback alone), with 95 % intervals."""
    out = ["| condition | axis | metric | best reading q̂̈ | its ratio | best without | its ratio | reader / without | "
           "K_a q̂̈ on / off |", "|---|---|---|---|---|---|---|---|---|"]
    out += [f"| {x['what'] if x['axis'] == 'pan' else ''} | {x['axis']} | {x['metric']} | {x['a']} | {x['a_cell']} | "
            f"{x['b']} | {x['b_cell']} | {x['duel']} | {x['piece']} |" for x in lines]
    return "\n".join(out)


def _readme(lines: list[dict]) -> str:
    """The README's short form: per condition and axis, the best q̂̈ reader over the best controller without."""
    out = ["| condition (tuned, equal torque) | axis | best reading q̂̈ ÷ best without | which |", "|---|---|---|---|"]
    out += [f"| {x['what'] if x['axis'] == 'pan' else ''} | {x['axis']} | {x['duel']} | {x['a']} ÷ {x['b']} |"
            for x in lines]
    return "\n".join(out)


def _tables(res: Results, experiment: str, folder: str, conds: tuple[tuple[str, str], ...]) -> str:
    """Per condition, every variant's ratios to the tuned hybrid law without AFB: the condition's error metric per
    axis and the RMS τ per axis (95 % intervals over the held-out seeds)."""
    out = []
    for name, what in conds:
        c = _Condition(res, experiment, folder, name)
        col = "disturbance_rms_e_deg" if c.disturbed else "rms_e_deg"
        label = "disturbance RMS e" if c.disturbed else "RMS e"
        out += [f"**{what}** (`scenarios/{folder}/{name}.toml`)", "",
                f"| variant | reads q̂̈ | pan {label} | tilt {label} | pan RMS τ | tilt RMS τ |",
                "|---|---|---|---|---|---|"]
        for v in c.variants:
            if v == BASELINE:
                continue
            out.append(f"| {v} | {'yes' if c.reads[v] else 'no'} | " + " | ".join(
                ratio_cell(ratio(c.rows, v, BASELINE, f"{ax}_{m}")) for m in (col, "rms_tau")
                for ax in ("pan", "tilt")) + " |")
        out.append("")
    return "\n".join(out).rstrip("\n")


def _render_when(res: Results) -> dict[str, str]:
    lines = _lines(res, "when", "when", WHEN)
    return {"when": _summary(lines), "when.tables": _tables(res, "when", "when", WHEN),
            "when.readme": _readme([x for x in lines if x["name"] in README_WHEN])}


def _render_tuned_on(res: Results) -> dict[str, str]:
    """The disturbance tunes, each on the disturbance's own RMS e and on the whole RMS e the tunes minimised."""
    lines = [x for cond in TUNED_ON for total in (False, True)
             for x in _lines(res, "tuned-on", "tuned", (cond,), total=total)]
    return {"tuned-on": _summary(lines), "tuned-on.tables": _tables(res, "tuned-on", "tuned", TUNED_ON)}



def _render_sensor_bandwidth(res: Results) -> dict[str, str]:
    """``sweeps/sensor_bandwidth.toml``: per sensor bandwidth (Hz) and axis, the disturbance's own RMS e of classic
    AFB, of itself with K_a = 0 and of the DOB, and the best controller without q̂̈, each over the tuned no-AFB
    law; then the better reader over the best without (95 % intervals over the held-out seeds)."""
    rows = [r["out"] for r in res.rows("sensor-bandwidth")]
    readers = ("afb_classic_tuned", "dob_tuned")
    without = ("computed_torque_tuned", "adaptive_full_tuned", "afb_classic_tuned_ka0")
    out = ["| sensor bandwidth (Hz) | axis | afb_classic_tuned | afb_classic_tuned_ka0 | dob_tuned | best without "
           "| best reader ÷ best without |", "|---|---|---|---|---|---|---|"]
    for bw in sorted({r["sensing.bandwidth_hz"] for r in rows}):
        at = {(r["variant"], r["seed"]): r for r in rows if r["sensing.bandwidth_hz"] == bw}
        for ax in ("pan", "tilt"):
            col = f"{ax}_disturbance_rms_e_deg"
            a, b = best(at, list(readers), col), best(at, list(without), col)
            cells = [ratio_cell(ratio(at, v, BASELINE, col)) for v in (readers[0], without[2], readers[1])]
            out.append(f"| {f'{bw:g}' if ax == 'pan' else ''} | {ax} | " + " | ".join(cells)
                       + f" | {b}: {ratio_cell(ratio(at, b, BASELINE, col))} | {ratio_cell(ratio(at, a, b, col))} |")
    return {"sensor-bandwidth": "\n".join(out)}


def _when_jobs() -> list[Job]:
    return condition_jobs("when", WHEN)


def _tuned_on_jobs() -> list[Job]:
    return condition_jobs("tuned", TUNED_ON)


def _sensor_bandwidth_jobs() -> list[Job]:
    return sweep_jobs(SENSOR_BANDWIDTH)


EXPERIMENTS = [
    Experiment("when", "the tuned contestants on each condition of docs/when-afb-helps.md, 8 held-out seeds, "
               "each plant ±10 % off the model: the summary, every variant's ratios and the README's five",
               ("when", "when.tables", "when.readme"), _when_jobs, _render_when,
               inputs=lambda: job_inputs(_when_jobs())),
    Experiment("tuned-on", "the disturbance tunes (scenarios/tuned/) on the same held-out seeds and plants, on the "
               "disturbance's own RMS e and on the whole RMS e", ("tuned-on", "tuned-on.tables"), _tuned_on_jobs,
               _render_tuned_on, inputs=lambda: job_inputs(_tuned_on_jobs())),
    Experiment("sensor-bandwidth", "sweeps/sensor_bandwidth.toml: the 6 Hz tunes with q̂̈ from a sensor of 10 Hz to "
               "1 kHz bandwidth", ("sensor-bandwidth",), _sensor_bandwidth_jobs, _render_sensor_bandwidth,
               inputs=lambda: job_inputs(_sensor_bandwidth_jobs())),
]
