"""``pantilt-mj plant`` and ``plant-check``: the plant's parameters, and MuJoCo's friction against the reference."""

from __future__ import annotations

import argparse
import sys

from .common import ANALYSIS_SECONDS, NON_NEGATIVE, SCENARIO_HELP, Progress, add_command, load, progress_flag


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    s = add_command(subparsers, "plant", "print the plant's parameters and the torque eq (42) needs",
                    "Print the MJCF plant's parameters (masses, lengths, motor inertia, friction, torque limits, "
                    "timestep) and the torque the paper's trajectory eq (42) needs on it.", run)
    s.add_argument("--model", metavar="MJCF", help="model file (default: pan_tilt.xml, shipped with the package)")

    s = add_command(subparsers, "plant-check",
                    "MuJoCo's friction against an independent Coulomb reference on a run's torque",
                    "Run a variant, replay its recorded torque open-loop in 0.5 s windows through MuJoCo (several "
                    "friction solver settings) and through the reference plant (eq 5 with ideal stick-slip friction, "
                    "solve_ivp with events), and report position, velocity and stop-time differences, a stick test's "
                    "creep and each setting's loop speed (models/README.md). Prints; writes nothing.", run)
    s.add_argument("scenario", metavar="SCENARIO", help=SCENARIO_HELP)
    s.add_argument("--variant", metavar="V",
                   help="variant whose torque is replayed (default afb_desired, else the first)")
    s.add_argument("--json", action="store_true", help="print everything (per window, per stop) as JSON")
    s.add_argument("--duration", type=ANALYSIS_SECONDS, metavar="S", help="override the run length, s")
    s.add_argument("--speed-seconds", type=NON_NEGATIVE, default=5.0, metavar="S",
                   help="simulated seconds of the closed loop timed per setting (0: skip; default 5)")
    progress_flag(s)


def run(args: argparse.Namespace) -> int:
    return cmd_plant(args) if args.command == "plant" else cmd_plant_check(args)


def cmd_plant(args: argparse.Namespace) -> int:
    from ..analysis.plant_report import format_plant_report, plant_report

    print(format_plant_report(plant_report(args.model)))
    return 0


def cmd_plant_check(args: argparse.Namespace) -> int:
    import json

    from ..analysis.plantcheck import SETTINGS, format_plant_check, plant_check, plant_check_seconds

    sc = load(args.scenario)
    total = plant_check_seconds(args.duration or sc.simulation.duration, sc.simulation.control_rate, len(SETTINGS),
                                speed_s=args.speed_seconds)
    progress = Progress(total, enabled=not args.no_progress and sys.stderr.isatty())
    try:
        res = plant_check(sc, args.variant, duration=args.duration, speed_s=args.speed_seconds, progress=progress)
    finally:
        progress.close()
    print(json.dumps(res, indent=1) if args.json else format_plant_check(res))
    return 0

