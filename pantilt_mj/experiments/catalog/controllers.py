"""Probes of single controllers: the printed law with the second observer's ε2 swept and with Ĵ frozen
(docs/afb.md, ``afb-eps2``), computed torque against a +30 % inertia its model does not know
(docs/controllers.md, ``ct-model-error``) and PD's measured disturbance-to-error gain beside the linear
model's (docs/when-afb-helps.md, ``sensitivity-pd``).
"""

from __future__ import annotations

import math

from ...plant.model import JOINTS
from ..tables import fenced
from ..base import Experiment, Job, Results, evaluator, job
from ..jobs import job_inputs, run_job, scenario_table

PAPER = "paper.toml"
EPS2 = (0.005, 0.010, 0.015, 0.030)  # s: the second observer's ε2
QDD_ERR = tuple(f"axes.{ax}.estimate_rms_err.qdd_rad_s2" for ax in JOINTS)  # the RMS error of q̂̈, rad/s²


def _eps2_id(eps2: float) -> str:
    return f"eps2={eps2:g}/afb"


def _eps2_jobs() -> list[Job]:
    """The printed law at each ε2 (s), then with Υ_J = 0 (Ĵ frozen at 0), and no-AFB: paper.toml, seed 0."""
    frozen = {"variants.afb.controller.Upsilon": [0.0, 0.0, 20.0, 20.0]}
    return [*(run_job(_eps2_id(e), PAPER, "afb", overrides={"observer.eps2": e}, extra=list(QDD_ERR)) for e in EPS2),
            run_job("upsilon_j=0/afb", PAPER, "afb", overrides=frozen), run_job("no_afb", PAPER, "no_afb")]


def _axes_line(r: dict, full: bool = True) -> str:
    """Per axis: RMS e (deg) and RMS τ (N·m); ``full``: also the final Ĵ (kg·m²), F̂s (N·m) and q̂̈'s RMS
    error (rad/s²)."""
    return "  ".join(f"{ax}: rms {r[f'{ax}_rms_e_deg']:.3f} tau {r[f'{ax}_rms_tau']:.2f}" + (
        f" J {r[f'{ax}_J_hat']:.2f} Fs {r[f'{ax}_Fs_hat']:.2f} qddErr {r[q]:.2f}" if full else "")
        for ax, q in zip(JOINTS, QDD_ERR))


def _render_eps2(res: Results) -> dict[str, str]:
    out = res.by_id("afb-eps2")
    lines = [f"eps2 {e:<5g} " + _axes_line(out[_eps2_id(e)]) for e in EPS2]
    lines += ["Upsilon_J = 0 (afb, J^ frozen at 0): " + _axes_line(out["upsilon_j=0/afb"], False),
              "no_afb for reference:                " + _axes_line(out["no_afb"], False)]
    return {"afb-eps2": fenced("\n".join(lines))}


CONTEST = "contest.toml"
OLD_RULE = {"kind": "computed_torque", "Kp": [820.0, 182.0], "Kd": [41.0, 13.0]}
DEFAULT_RULE = {"kind": "computed_torque"}
FINE_ENCODER = {"encoder.counts_per_rev": 2 ** 26, "encoder.noise_counts": 0.0}
HEAVY = {"plant.J": [3.51, 1.95]}  # kg·m²: +30 % on both axes, the model left at the file's
#: (label, controller table, further overrides, the loop's true_state switch)
CT_CASES = (("Kp 820, 182; Kd 41, 13 (the old rule)", OLD_RULE, {}, False),
            ("the default (equal-strength) rule", DEFAULT_RULE, {}, False),
            ("default rule, 2^26-count encoder, no noise", DEFAULT_RULE, FINE_ENCODER, False),
            ("default rule, exact q, q̇, q̈ (tests' switch)", DEFAULT_RULE, {}, True))


def _ct_jobs() -> list[Job]:
    """Each case on contest.toml without its events, one variant ``ct`` (also its compare baseline, which must
    name a variant), on the file's plant and the heavy one."""
    out = []
    for i, (_what, ctl, upd, exact) in enumerate(CT_CASES):
        for plant, heavy in (("default", {}), ("heavy", HEAVY)):
            over = {"events": [], "variants": {"ct": {"controller": ctl}}, "compare.baseline": "ct", **upd, **heavy}
            switch = {"true_state": True} if exact else {}
            out.append(run_job(f"case{i}/{plant}", CONTEST, "ct", overrides=over, **switch))
    return out


def _render_ct(res: Results) -> dict[str, str]:
    """Per case and axis: RMS e (deg) on the default plant, with +30 % J, and their ratio."""
    out = res.by_id("ct-model-error")
    lines = ["| gains, sensing | pan RMS e default plant (°) | pan, +30 % J | ratio | tilt default | tilt, +30 % J | "
             "ratio |", "| --- | --- | --- | --- | --- | --- | --- |"]
    for i, (what, *_rest) in enumerate(CT_CASES):
        a, b = out[f"case{i}/default"], out[f"case{i}/heavy"]
        cells = [f"{a[c]:.4f} | {b[c]:.4f} | {b[c] / a[c]:.2f}" for c in (f"{ax}_rms_e_deg" for ax in JOINTS)]
        lines.append(f"| {what} | " + " | ".join(cells) + " |")
    return {"ct-model-error": "\n".join(lines)}


SINE = "sine_disturbance.toml"


@evaluator("controllers.sensitivity")
def _sensitivity(a: dict) -> dict:
    """``pantilt-mj sensitivity``'s JSON (less the PNG's path): the measured and predicted e/d of ``variant``
    on ``scenario`` at ``freqs`` (Hz), sine ``amplitude`` (N·m), runs of ``duration`` (s)."""
    from ...analysis.sensitivity import measure

    _t, sc = scenario_table(a["scenario"])
    res = measure(sc, a["variant"], a["freqs"], a["amplitude"], a["duration"])
    return {k: v for k, v in res.items() if k != "_plot"}


def _sensitivity_jobs() -> list[Job]:
    return [job("pd", "controllers.sensitivity", scenario=SINE, variant="pd", freqs=[2.0, 6.0, 20.0], amplitude=1.0,
                duration=3.0)]


def _render_sensitivity(res: Results) -> dict[str, str]:
    """The measured and predicted gains (deg per N·m), their ratio and phases (deg), per axis and frequency."""
    rep = res.out("sensitivity-pd", "pd")
    lines = ["| axis | Hz | measured | predicted | measured / predicted | phase measured / predicted (deg) |",
             "| --- | --- | --- | --- | --- | --- |"]
    for ax, a in rep["axes"].items():
        for p in a["points"]:
            m, q = math.degrees(p["measured_gain"]), math.degrees(p["predicted_gain"])
            lines.append(f"| {ax} | {p['hz']:g} | {m:.4g} | {q:.4g} | {m / q:.3f} | "
                         f"{p['measured_phase_deg']:.1f} / {p['predicted_phase_deg']:.1f} |".replace("-", "−"))
    return {"sensitivity-pd": "\n".join(lines)}


EXPERIMENTS = [
    Experiment("afb-eps2", "the printed law on paper.toml with the second observer's ε2 swept, then with Ĵ frozen "
               "at 0 (Υ_J = 0), and no-AFB", ("afb-eps2",), _eps2_jobs, _render_eps2,
               inputs=lambda: job_inputs(_eps2_jobs())),
    Experiment("ct-model-error", "computed torque with the plant's J +30 % while its model keeps the file's, at the "
               "old rule's and the default gains, with a fine encoder and with exact state (contest.toml, no events)",
               ("ct-model-error",), _ct_jobs, _render_ct, inputs=lambda: job_inputs(_ct_jobs()),
               stratum=lambda j: j["id"].split("/")[0]),
    Experiment("sensitivity-pd", "PD's measured disturbance-to-error gain on sine_disturbance.toml at 2, 6 and "
               "20 Hz beside the linear model's", ("sensitivity-pd",), _sensitivity_jobs, _render_sensitivity,
               inputs=lambda: job_inputs(_sensitivity_jobs())),
]
