"""Two probes of docs/robustness.md's findings: the off-period disturbance's pieces of the printed law
switched off one at a time (``offperiod-pieces``), and the dropout width at which the AFB variants trip the
divergence detector (``dropout-widths``).
"""

from __future__ import annotations

from ...plant.model import JOINTS
from ..tables import fenced
from ..base import Experiment, Job, Results
from ..jobs import job_inputs, run_job

OFFPERIOD = "offperiod_disturbance.toml"

#: variants added to offperiod_disturbance.toml: the printed law less ë in δ, no-AFB plus ë in δ alone, plus
#: the inertia feedforward alone and plus the feedforward with a fixed larger δ0 (no acceleration anywhere)
PIECES = {
    "afb_no_delta": {"afb": True, "controller": {"acc_in_delta": False}},
    "plus_delta": {"afb": True, "controller": {"K2": [0, 0], "Upsilon": [0, 0, 20, 20]}},
    "plus_ff": {"afb": False, "controller": {"no_afb_feedforward": True}},
    "plus_ff_d03": {"afb": False, "controller": {"no_afb_feedforward": True, "delta0": 0.03}},
}
#: the rows of the table, in order (the scenario's own variants first); each over no_afb
PIECE_ROWS = ("afb", "afb_desired", *PIECES)


def _offperiod_jobs() -> list[Job]:
    over = {f"variants.{k}": v for k, v in PIECES.items()}
    return [run_job(v, OFFPERIOD, v, overrides=over) for v in ("no_afb", *PIECE_ROWS)]


def _render_offperiod(res: Results) -> dict[str, str]:
    """Per variant: its RMS e over no_afb's, per axis, and its pan RMS τ over no_afb's (whole run)."""
    out = res.by_id("offperiod-pieces")
    ref = out["no_afb"]
    lines = []
    for v in PIECE_ROWS:
        r = out[v]
        lines.append(" ".join([f"{v:<12}", *(f"{ax} {r[f'{ax}_rms_e_deg'] / ref[f'{ax}_rms_e_deg']:.2f}"
                                             for ax in JOINTS),
                               f"pan RMS tau {r['pan_rms_tau'] / ref['pan_rms_tau']:.2f}"]))
    return {"offperiod-pieces": fenced("\n".join(lines))}


DROPOUT = "encoder_dropout.toml"
DROPOUT_AT = 20.0  # s: the one dropout's start
WIDTHS = (0.010, 0.015, 0.020, 0.030, 0.050, 0.100)  # s: its lengths
DROPOUT_VARIANTS = ("afb", "no_afb", "afb_desired")
WORST = "from_first_event.axes.pan.worst_e_deg"


def _dropout_id(width: float, variant: str) -> str:
    return f"dropout={width * 1000:g}ms/{variant}"


def _dropout_jobs() -> list[Job]:
    """encoder_dropout.toml with its events replaced by one dropout at :data:`DROPOUT_AT` of each width."""
    return [run_job(_dropout_id(w, v), DROPOUT, v, extra=[WORST],
                    overrides={"events": [{"kind": "encoder_dropout", "at": DROPOUT_AT, "end": DROPOUT_AT + w}]})
            for w in WIDTHS for v in DROPOUT_VARIANTS]


def _render_dropout(res: Results) -> dict[str, str]:
    """Per width: each variant's time of divergence (s), or its worst pan error (deg) from the dropout on."""
    out = res.by_id("dropout-widths")
    lines = []
    for w in WIDTHS:
        cells = []
        for v in DROPOUT_VARIANTS:
            r = out[_dropout_id(w, v)]
            cells.append(f"{v} " + (f"diverged at {r['t_end']:.3f} s" if r["status"] != "completed"
                                    else f"worst {r[WORST]:.2f}°"))
        lines.append(f"dropout {w * 1000:3.0f} ms: " + "; ".join(cells))
    return {"dropout-widths": fenced("\n".join(lines))}


EXPERIMENTS = [
    Experiment("offperiod-pieces", "offperiod_disturbance.toml's printed law and desired reading beside the "
               "printed law less ë in δ, no-AFB plus ë in δ alone, plus the feedforward alone and with δ0 = 0.03",
               ("offperiod-pieces",), _offperiod_jobs, _render_offperiod,
               inputs=lambda: job_inputs(_offperiod_jobs())),
    Experiment("dropout-widths", "encoder_dropout.toml with one dropout at t = 20 s of each width: each variant's "
               "fate and worst pan error from the dropout on", ("dropout-widths",), _dropout_jobs, _render_dropout,
               inputs=lambda: job_inputs(_dropout_jobs())),
]
