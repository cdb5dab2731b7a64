"""``pantilt-mj sensitivity``: the measured disturbance-to-error gain of a variant beside linear's prediction."""

from __future__ import annotations

import argparse
import json

from ..errors import UserError
from ..output.files import Outputs
from .common import SCENARIO_HELP, SECONDS, add_command, check_duration, flag_type, float_where, load, lock, out_top


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    s = add_command(
        subparsers, "sensitivity", "measured |e/d|(f) of the nonlinear loop beside pantilt-mj linear's prediction",
        "Replace the scenario's torque disturbances by a sine on every axis at each frequency, run the variant and "
        "its undisturbed twin, and report the disturbance-to-error gain and phase of the steady part (the run's "
        "second half) beside the linear model's prediction for the same kind; write "
        "OUT/<scenario>/<variant>/sensitivity.png (docs/when-afb-helps.md).", run)
    s.add_argument("scenario", metavar="SCENARIO", help=SCENARIO_HELP)
    s.add_argument("--variant", metavar="V", help="variant name (default: the scenario's first)")
    s.add_argument("--freqs", metavar="HZ,HZ", default="2,4,6,10,20",
                   help="comma-separated disturbance frequencies, Hz (default 2,4,6,10,20)")
    s.add_argument("--amplitude", type=flag_type(float_where(lambda v: v > 0), "a positive number of N·m"),
                   default=1.0, metavar="NM", help="the sine's amplitude on every axis, N·m (default 1)")
    s.add_argument("--duration", type=SECONDS, metavar="S",
                   help="each run's length, simulated seconds (default: the scenario's)")
    s.add_argument("--json", action="store_true", help="print the result as JSON (axes.<axis>.points)")
    s.add_argument("--out", metavar="OUT", help="results folder; the PNG goes to OUT/<scenario>/<variant>/ (default: runs)")
    s.add_argument("--force", action="store_true", help="replace an existing sensitivity.png")


def run(args: argparse.Namespace) -> int:
    from ..analysis.sensitivity import format_sensitivity, measure, parse_freqs, write_png
    from ..scenario.schema import wrap

    sc = load(args.scenario)
    variant = sc.pick_variant(args.variant)
    freqs = parse_freqs(args.freqs)
    check_duration(args, sc)
    png = out_top(args) / sc.name / variant / "sensitivity.png"
    lock(args, png.parent.parent, "run folder")
    with Outputs(force=args.force, root=out_top(args)) as outputs:
        outputs.add(png)
        try:
            res = measure(sc, variant, freqs, args.amplitude, args.duration)
        except UserError as exc:
            raise wrap(sc.path, exc) from None
        write_png(res, outputs.stage(png))
    out = {k: v for k, v in res.items() if k != "_plot"} | {"png": str(png)}
    print(json.dumps(out, indent=2, allow_nan=False) if args.json else f"{format_sensitivity(res)}\nwrote {png}")
    return 0
