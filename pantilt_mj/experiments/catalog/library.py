"""The scenario library as ``compare`` runs it, and the blocks read from it: the robustness table
(docs/robustness.md), the paper's Tables 1-2 (docs/results.md), the README's answer and disturbance
tables and the attribution (docs/afb.md); and baselines.toml's own compare (docs/controllers.md, where
``experiments verify baselines`` is the cheap check of every kind's default gains).
"""

from __future__ import annotations

from ...library import scenario_dir
from ...output.report import format_robustness, format_scenario, robustness_entry
from ..tables import fenced
from ..base import Experiment, Results
from ..compare import compare_jobs, compared
from ..jobs import job_inputs

#: every file of the scenario library (scenarios/*.toml), by file name: what ``compare scenarios/*.toml`` runs
def _library() -> list[str]:
    return sorted(p.name for p in scenario_dir().glob("*.toml"))


def _library_jobs() -> list[dict]:
    return [j for ref in _library() for j in compare_jobs(ref)]



def _render_library(res: Results) -> dict[str, str]:
    """``compare scenarios/*.toml --check --no-record --out runs/library`` as it prints."""
    lines, entries = [], []
    for ref in _library():
        c = compared(res, "library", ref)
        entries.append(robustness_entry(c.scenario, c.summary))
        failed = [(m, d) for m, ok, d in c.checks if not ok]
        name = c.scenario.name
        lines += [f"  check FAIL {name}: {m}: {d}" for m, d in failed]
        lines.append(f"{name}: {len(failed)} expectation(s) do not hold" if failed
                     else f"{name}: all {len(c.checks)} expectation(s) hold")
    lines += ["", format_robustness(entries),
              f"wrote runs/library/<scenario>/compare.json for {len(entries)} scenarios",
              "wrote runs/library/robustness.csv, runs/library/robustness.json"]
    return {"library": fenced("\n".join(lines))}


def _ratio_table(res: Results, ref: str, rows: list[tuple[str, str]]) -> str:
    """The named variants' ratios over the scenario's baseline (RMS e per axis, pan RMS τ)."""
    r = compared(res, "library", ref).summary["ratios"]
    out = ["| variant | RMS e pan ÷ no-AFB | RMS e tilt ÷ no-AFB | RMS τ pan ÷ no-AFB |", "|---|---|---|---|"]
    for key, what in rows:
        x = r.get(key) or {"pan": {"rms_e_deg": 1.0, "rms_tau": 1.0}, "tilt": {"rms_e_deg": 1.0}}
        out.append(f"| {what} | {x['pan']['rms_e_deg']:.2f} | {x['tilt']['rms_e_deg']:.2f} | {x['pan']['rms_tau']:.2f} |")
    return "\n".join(out)


def _between(text: str, start: str, stop: str) -> str:
    """The lines of ``text`` from the first starting with ``start`` up to, not including, one starting with
    ``stop``."""
    lines = text.splitlines()
    i = next(k for k, ln in enumerate(lines) if ln.startswith(start))
    j = next((k for k in range(i, len(lines)) if lines[k].startswith(stop)), len(lines))
    return "\n".join(lines[i:j]).rstrip("\n")


def _render_answer(res: Results) -> dict[str, str]:
    c = compared(res, "library", "ablation.toml")
    text = format_scenario(c.scenario, c.summary, c.metrics)
    return {
        "answer": _ratio_table(res, "ablation.toml", [
            ("no_afb", "no-AFB (the paper's comparison)"), ("afb", "AFB as printed: W from the measured q̂̈"),
            ("minus_meas", "AFB, desired-compensation reading W(q̇d, q̈d)"),
            ("plus_ff", "no-AFB + the inertia feedforward Ĵ q̈d alone"),
            ("plus_ff_meas", "no-AFB + feedforward from the measured q̂̈")]),
        "answer.attribution": fenced(_between(text, "Attribution over", "Learning curves")),
        "answer.variants": _ratio_table(res, "ablation.toml", [
            ("minus_meas_adapt", "printed law, q̈_d in the adaptation only"),
            ("minus_meas_ff", "printed law, q̈_d in τ_a only"), ("no_afb_desired", "no-AFB with sgn q̇_d"),
            ("plus_ff_desired", "no-AFB + (a), sgn q̇_d")]),
    }


def _render_paper(res: Results) -> dict[str, str]:
    """``compare paper``'s printed report from Table 1 on."""
    c = compared(res, "library", "paper.toml")
    return {"paper-tables": fenced(_between(format_scenario(c.scenario, c.summary, c.metrics), "Table 1.", "\0"))}


def _render_disturbance(res: Results) -> dict[str, str]:
    """sine_disturbance.toml's disturbance-only RMS e and RMS τ of three controllers over its baseline (each run
    less its undisturbed twin)."""
    s = compared(res, "library", "sine_disturbance.toml").summary
    b = s["baseline"]
    out = [f"| controller (default gains, one rule) | RMS e pan ÷ {b} | tilt ÷ {b} | RMS τ pan ÷ {b} |",
           "|---|---|---|---|"]
    for key, what in (("afb_classic", "PD + classic AFB, K_a = J_n (compensated)"),
                      ("dob", "a disturbance observer"), ("computed_torque", "computed torque")):
        r = {ax: s["ratios"][key][ax]["disturbance"] for ax in ("pan", "tilt")}
        out.append(f"| {what} | {r['pan']['rms_e_deg']:.2f} | {r['tilt']['rms_e_deg']:.2f} | {r['pan']['rms_tau']:.2f} |")
    return {"disturbance": "\n".join(out)}


def _render_baselines(res: Results) -> dict[str, str]:
    """Every variant of baselines.toml: its kind, whether it reads q̂̈, per axis worst and RMS e (deg), RMS τ
    and chatter τ (N·m)."""
    c = compared(res, "baselines", "baselines.toml")
    label = {"afb": "afb (paper's law)", "afb_classic": "afb_classic (compensated)"}
    cols = ("worst_e_deg", "rms_e_deg", "rms_tau", "chatter_tau")
    head = ("worst e (°)", "RMS e (°)", "RMS τ (N·m)", "chatter τ (N·m)")
    out = ["| variant | kind | reads q̂̈ | " + " | ".join(f"{ax} {h}" for ax in ("pan", "tilt") for h in head) + " |",
           "|---|---|---|" + "---|" * 2 * len(cols)]
    for v, r in c.summary["variants"].items():
        kind = r["controller"]["kind"] if isinstance(r["controller"], dict) else r["controller"]
        out.append(f"| {label.get(v, v)} | {kind} | {'yes' if r['reads_acceleration'] else 'no'} | "
                   + " | ".join(f"{r['axes'][ax][c]:.3f}" for ax in ("pan", "tilt") for c in cols) + " |")
    return {"baselines": "\n".join(out)}


def _render_all(res: Results) -> dict[str, str]:
    return {**_render_library(res), **_render_answer(res), **_render_paper(res), **_render_disturbance(res)}


EXPERIMENTS = [
    Experiment("library", "every shipped scenario's variants at their defaults, as compare --check runs them; "
               "the ablation's ratios and attribution, the paper's Tables 1-2 and the 6 Hz disturbance table "
               "are read from its rows",
               ("library", "answer", "answer.attribution", "answer.variants", "paper-tables", "disturbance"),
               _library_jobs, _render_all, inputs=lambda: job_inputs(_library_jobs())),
    Experiment("baselines", "every kind of baselines.toml at its default gains",
               ("baselines",), lambda: compare_jobs("baselines.toml"), _render_baselines,
               inputs=lambda: job_inputs(compare_jobs("baselines.toml"))),
]
