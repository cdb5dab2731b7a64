"""``pantilt-mj run``: one variant of a scenario, its metrics.json and run.rrd."""

from __future__ import annotations

import argparse
import sys

from ..output.files import Outputs
from .common import (EXIT_INTERRUPTED, SCENARIO_HELP, add_command, check_viewer_flags, declare_recording,
                     engine_override, error_file, exit_for, load, lock, log_run, log_to, out_top, preflight,
                     print_status, recorder, run_flags, wrote)


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    s = add_command(subparsers, "run", "run one variant of a scenario",
                    "Run one controller variant of a scenario; write OUT/<scenario>/<variant>/metrics.json and "
                    "run.rrd (a Rerun recording).", run)
    s.add_argument("scenario", metavar="SCENARIO", help=SCENARIO_HELP)
    s.add_argument("--variant", metavar="V", help="variant name (default: the scenario's first, afb for paper)")
    s.add_argument("--live", action="store_true",
                   help="spawn a Rerun viewer and stream while running (needs a display; the file is still written)")
    s.add_argument("--connect", metavar="URL",
                   help="also stream to a running Rerun viewer, e.g. rerun+http://127.0.0.1:9876/proxy")
    run_flags(s)


def run(args: argparse.Namespace) -> int:
    from ..runner import run_variant

    sc = engine_override(load(args.scenario), args)
    variant = sc.pick_variant(args.variant)
    check_viewer_flags(args)
    out = out_top(args) / sc.name / variant
    lock(args, out.parent, "run folder")
    outputs = Outputs(force=args.force, root=out_top(args))
    outputs.add(out / "metrics.json")
    error_file(outputs, out)
    declare_recording(outputs, out / "run.rrd", args.no_record)
    loops = preflight(sc, [variant], args)  # builds the controller: a user's module is imported only now
    with outputs:
        rec = recorder(args, sc, outputs, out / "run.rrd", ["run"], variant)
        try:
            try:
                vr = run_variant(sc, variant, seed=args.seed, duration=args.duration, on_chunk=log_to(rec, "run"),
                                 loop=loops.get(variant))
            except KeyboardInterrupt as exc:
                partial = getattr(exc, "partial", None)  # runner.RunInterrupted: the run up to Ctrl-C
                if partial is None:
                    raise
                outputs.write_json(out / "metrics.json", partial.metrics)
                log_run(rec, "run", partial)
                if rec is not None:
                    rec.finish(partial.metrics)
                written = outputs.commit_partial()
                print(f"{sc.name} [{variant}]: interrupted at t = {partial.metrics['t_end']:.3f} s; "
                      f"{wrote(written)} (previous results untouched)", file=sys.stderr)
                print("interrupted", file=sys.stderr)
                return EXIT_INTERRUPTED
            outputs.write_json(out / "metrics.json", vr.metrics)
            error_file(outputs, out, vr)
            log_run(rec, "run", vr)
            if rec is not None:
                rec.finish(vr.metrics)
        finally:
            if rec is not None:
                rec.close()
    print_status(sc.name, variant, vr.metrics)
    print(wrote(outputs.targets))
    return exit_for(vr.metrics["status"])

