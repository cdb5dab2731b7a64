"""docs/results.md's "Drive compliance, backlash, current loop": the drive scenarios beside the rigid paper
run (``drives``), and when acceleration feedback stops helping on a compliant or lagging drive: the drive
stiffness scaled down with the encoder on the rotor (``drive-sweep``) or on the link (``drive-sweep-link``),
and the current loop's time constant swept on the rigid plant (``drive-lags``).

The sweeps run compliance.toml's (or actuator_lag.toml's) three variants, plus the feedforward-only reading
(``no_afb_feedforward``: no AFB, Ĵ q̈_d kept), classic AFB and the DOB (the two baselines that feed q̂̈
back). A stiffness scale s multiplies k on both joints and c by √s (the damping ratio kept at 0.05).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ...plant.model import JOINTS
from ..tables import fenced
from ..base import Experiment, Job, Results
from ..jobs import job_inputs, run_job, scenario_table

DRIVE_VARIANTS = ("afb", "no_afb", "afb_desired")
RIPPLE = "torque_ripple.toml"
#: (label, scenario, overrides): the rigid paper run, the drive scenarios, torque_ripple's changes one at a time
DRIVE_CASES = (("paper (rigid)", "paper.toml", {}), ("compliance", "compliance.toml", {}),
               ("backlash", "backlash.toml", {}), ("actuator_lag", "actuator_lag.toml", {}),
               ("torque_ripple", RIPPLE, {}),
               ("ripple: K_t only", RIPPLE, {"plant.cogging_amplitude": [0.0, 0.0]}),
               ("ripple: cogging only", RIPPLE, {"plant.torque_constant_scale": [1.0, 1.0]}))


def _drives_jobs() -> list[Job]:
    return [run_job(f"{what}/{v}", ref, v, overrides=over) for what, ref, over in DRIVE_CASES for v in DRIVE_VARIANTS]


def _render_drives(res: Results) -> dict[str, str]:
    """Per case and variant: pan / tilt RMS e (deg), their ratios over no_afb, pan RMS τ (N·m), pan RMS e in
    the last period (deg), the final pan Ĵ (kg·m²) and F̂s (N·m)."""
    out = res.by_id("drives")
    lines = ["RMS e (deg) and RMS τ (N·m), pan / tilt; ÷: over no_afb; last: pan RMS e, last period (deg);",
             "Ĵ (kg·m²) and F̂s (N·m): pan, at the end",
             f"{'scenario':20s} {'variant':11s} {'RMS e':>13s} {'÷ no_afb':>11s} {'pan RMS τ':>9s} {'last':>6s} "
             f"{'Ĵ':>5s} {'F̂s':>6s}"]
    for what, _ref, _over in DRIVE_CASES:
        b = out[f"{what}/no_afb"]
        for i, v in enumerate(DRIVE_VARIANTS):
            r = out[f"{what}/{v}"]
            ratio = "" if v == "no_afb" else (f"{r['pan_rms_e_deg'] / b['pan_rms_e_deg']:.2f} / "
                                              f"{r['tilt_rms_e_deg'] / b['tilt_rms_e_deg']:.2f}")
            J = "n/a" if v == "no_afb" else f"{r['pan_J_hat']:.2f}"
            lines.append(f"{what if i == 0 else '':20s} {v:11s} {r['pan_rms_e_deg']:.3f} / {r['tilt_rms_e_deg']:.3f} "
                         f"{ratio:>11s} {r['pan_rms_tau']:9.2f} {r['pan_last_period_rms_e_deg']:6.3f} {J:>5s} "
                         f"{r['pan_Fs_hat']:6.2f}")
    return {"drives": fenced("\n".join(lines))}


#: variants added to the scenario's own: the feedforward-only reading and the baselines that read q̂̈
EXTRA = {"no_afb_feedforward": {"afb": False, "controller": {"no_afb_feedforward": True}},
         "afb_classic": {"controller": {"kind": "afb_classic"}},
         "dob": {"controller": {"kind": "dob"}}}
SATURATED = 0.01  # fraction of ticks at the torque limit on an axis that counts as saturating
SCALES = (1.0, 0.25, 0.0625, 0.015625)  # drive stiffness scales, stiff to soft
LAGS = (0.001, 0.003, 0.01, 0.03)  # s: current-loop time constants, short to long
#: rotor and link inertias (kg·m²) per axis, for the resonance the table prints: the default plant's
ROTOR_LINK = ((2.7, 2.199), (1.5, 0.0744))


def resonance_hz(k: float, jm: float, jl: float) -> float:
    """A two-mass drive's resonance √(k (1/J_m + 1/J_l)) in Hz (k in N·m/rad, inertias in kg·m²)."""
    return math.sqrt(k * (1.0 / jm + 1.0 / jl)) / (2 * math.pi)


@dataclass(frozen=True)
class DriveSweep:
    """One sweep: the drive stiffness scaled on compliance.toml with the encoder on ``encoder``, or
    (``lags``) actuator_lag.toml's current-loop lag swept on the rigid plant."""

    name: str
    encoder: str | None  # "motor" or "link"; None: the lag sweep (the scenario's own encoder)

    @property
    def lags(self) -> bool:
        return self.encoder is None

    @property
    def scenario(self) -> str:
        return "actuator_lag.toml" if self.lags else "compliance.toml"

    def points(self) -> list[tuple[str, float | None]]:
        """(row label, value): the reference row (rigid; no lag), then each scale or lag (s)."""
        first = "none" if self.lags else "rigid"
        return [(first, None), *((f"{x:g}", x) for x in (LAGS if self.lags else SCALES))]

    def variants(self) -> list[str]:
        _t, sc = scenario_table(self.scenario)
        return [*sc.variants, *EXTRA]

    def overrides(self, x: float | None) -> dict:
        """The row's plant (and encoder side), and the added variants."""
        over: dict[str, object] = {f"variants.{k}": {**v, "label": k} for k, v in EXTRA.items()}
        over["encoder.side"] = self.encoder
        if self.lags:
            over["plant.actuator_tau_s"] = None if x is None else [x, x]
            return over
        _t, sc = scenario_table(self.scenario)
        k0, c0 = sc.plant.stiffness, sc.plant.joint_damping
        over["plant.stiffness"] = None if x is None else [k * x for k in k0]
        over["plant.joint_damping"] = None if x is None else [c * math.sqrt(x) for c in c0]
        return over

    def frequencies(self, x: float | None) -> tuple[str, str]:
        """The row's two frequency cells: the current loop's bandwidth (Hz), or each axis' drive resonance."""
        if self.lags:
            return ("-" if x is None else f"{1 / (2 * math.pi * x):.0f}", "")
        if x is None:
            return ("-", "-")
        _t, sc = scenario_table(self.scenario)
        return tuple(f"{resonance_hz(k * x, jm, jl):.1f}" for k, (jm, jl) in zip(sc.plant.stiffness, ROTOR_LINK))

    def row_id(self, label: str, x: float | None) -> str:
        """A row's id prefix: ``rigid``, ``scale=0.25``; ``none``, ``lag=0.003``."""
        return label if x is None else f"{'lag' if self.lags else 'scale'}={label}"

    def jobs(self) -> list[Job]:
        return [run_job(f"{self.row_id(label, x)}/{v}", self.scenario, v, overrides=self.overrides(x))
                for label, x in self.points() for v in self.variants()]

    def render(self, res: Results) -> dict[str, str]:
        """Per row and variant: pan / tilt RMS e (deg), their ratios over no_afb, the larger axis' saturation
        fraction and the run's status; then, per variant, the first row at which it saturates or diverges."""
        out = res.by_id(self.name)
        head = ("scale", "f pan Hz", "f tilt Hz") if not self.lags else ("tau s", "f_c Hz", "")
        lines = [("current-loop lag on the rigid plant" if self.lags else f"encoder on the {self.encoder}")
                 + "; RMS true error (deg) per axis; ratio = variant / no_afb",
                 f"{head[0]:>9} {head[1]:>8} {head[2]:>9} {'variant':<18} {'pan RMS e':>9} {'tilt RMS e':>10}"
                 f" {'÷ pan':>6} {'÷ tilt':>6}  saturation  status"]
        first_bad: dict[str, str] = {}
        for label, x in self.points():
            f = self.frequencies(x)
            base = out[f"{self.row_id(label, x)}/no_afb"]
            for v in self.variants():
                r = out[f"{self.row_id(label, x)}/{v}"]
                both = r["status"] == base["status"] == "completed"  # a diverged run's errors are partial
                ratio = [f"{_num(r[c]) / _num(base[c]):>6.2f}" if both else f"{'n/a':>6}"
                         for c in (f"{ax}_rms_e_deg" for ax in JOINTS)]
                sat = max(r[f"{ax}_saturation_fraction"] or 0.0 for ax in JOINTS)
                lines.append(f"{label:>9} {f[0]:>8} {f[1]:>9} {v:<18} {_num(r['pan_rms_e_deg']):>9.3f} "
                             f"{_num(r['tilt_rms_e_deg']):>10.3f} {ratio[0]} {ratio[1]}  sat {sat:6.1%}  {r['status']}"
                             + (f" at {r['t_end']:.2f} s" if r["status"] == "diverged" else ""))
                if v not in first_bad and (r["status"] == "diverged" or sat > SATURATED):
                    where = (f"lag {label} s (current loop {f[0]} Hz)" if self.lags else
                             f"scale {label} (f pan {f[0]} Hz, tilt {f[1]} Hz)")
                    first_bad[v] = (f"{r['status']} at {where}" if r["status"] == "diverged" else
                                    f"saturates ({sat:.1%} of ticks) at {where}")
        lines += ["", "the first row at which each variant saturates or diverges (rows from "
                  + ("short lag to long):" if self.lags else "stiff to soft):")]
        lines += [f"  {v:<18} {first_bad.get(v, 'neither, on every row')}" for v in self.variants()]
        return {self.name: fenced("\n".join(lines))}


def _num(x: float | None) -> float:
    """A stored metric; None (a non-finite value, as a sweep row stores it) as NaN."""
    return math.nan if x is None else x


SWEEPS = (DriveSweep("drive-sweep", "motor"), DriveSweep("drive-sweep-link", "link"), DriveSweep("drive-lags", None))
_WHAT = {"drive-sweep": "compliance.toml's variants, the feedforward-only reading, classic AFB and the DOB with the "
                        "drive stiffness scaled down, encoder on the rotor",
         "drive-sweep-link": "drive-sweep with the encoder on the link (non-collocated)",
         "drive-lags": "the same variants on actuator_lag.toml with the current-loop lag swept, rigid plant"}

EXPERIMENTS = [
    Experiment("drives", "the rigid paper run beside the drive scenarios and torque_ripple's two changes one at a "
               "time", ("drives",), _drives_jobs, _render_drives, inputs=lambda: job_inputs(_drives_jobs())),
    *(Experiment(s.name, _WHAT[s.name], (s.name,), s.jobs, s.render, inputs=lambda s=s: job_inputs(s.jobs()))
      for s in SWEEPS),
]
