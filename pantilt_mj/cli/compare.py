"""``pantilt-mj compare``: every variant of one or more scenarios; Tables 1-2, or the robustness table."""

from __future__ import annotations

import argparse
import textwrap
import sys
from pathlib import Path

from ..errors import UserError
from ..output.files import Outputs
from ..output.report import WIDTH, format_robustness, format_scenario, robustness_entry, robustness_files
from .common import (EXIT_CHECK, EXIT_DIVERGED, EXIT_INTERRUPTED, SCENARIO_HELP, add_command, chain,
                     declare_recording, engine_override, error_file, load, lock, log_run, log_to, out_top, preflight,
                     progress_flag, record_file, record_file_on, record_signals, recorder, run_flags, status_line,
                     wrote, Progress)


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    s = add_command(subparsers, "compare",
                    "run every variant and print Tables 1-2 (several scenarios: the robustness table)",
                    "Run every variant of each scenario; print the paper's Tables 1-2 with our figures and ratios; "
                    "write OUT/<scenario>/compare.json, compare.rrd and <variant>/metrics.json (with --record-file "
                    "<variant>/record.arrow too). Several scenarios "
                    "also give the robustness table, OUT/robustness.csv and .json.", run)
    s.add_argument("scenario", nargs="+", metavar="SCENARIO", help=SCENARIO_HELP)
    s.add_argument("--check", action="store_true", help="exit 1 when the scenario's [expect] does not hold")
    s.add_argument("--wide", action="store_true",
                   help=f"print the full-width tables (default: every line fits {WIDTH} columns; the files hold "
                        "everything either way)")
    progress_flag(s)
    run_flags(s)


def _check_line(ok: bool, metric: str, detail: str, wide: bool) -> str:
    """One ``--check`` result, wrapped to the terminal width unless ``wide``."""
    text = f"  check {'ok  ' if ok else 'FAIL'} {metric}: {detail}"
    return text if wide else "\n".join(textwrap.wrap(text, WIDTH, subsequent_indent=" " * 13))


def _robustness_targets(top: Path) -> list[Path]:
    return [top / "robustness.csv", top / "robustness.json"]


def run(args: argparse.Namespace) -> int:
    from ..output.record_file import RECORD_FILE
    from ..runner import compare_summary, evaluate_checks, run_variant

    scenarios = [engine_override(load(p), args) for p in args.scenario]  # validate every file before running any
    names = [sc.name for sc in scenarios]
    if len(set(names)) != len(names):
        raise UserError(f"scenario names must be unique in one compare, got {names}")
    multi = len(scenarios) > 1
    top = out_top(args)
    outs = {sc.name: top / sc.name for sc in scenarios}
    for folder in [*outs.values(), *([top] if multi else [])]:
        lock(args, folder, "run folder")
    outputs = Outputs(force=args.force, root=top)
    for sc in scenarios:
        out = outs[sc.name]
        outputs.add(out / "compare.json", *(out / v / "metrics.json" for v in sc.variants))
        for v in sc.variants:
            error_file(outputs, out / v)
            declare_recording(outputs, out / v / RECORD_FILE, not record_file_on(args, sc))
        declare_recording(outputs, out / "compare.rrd", args.no_record)
    if multi:
        outputs.add(*_robustness_targets(top))
    # builds the controllers: a user's module is imported only once the outputs are free; their loops then run
    loops = {sc.name: preflight(sc, list(sc.variants), args, keep_record=not args.no_record) for sc in scenarios}
    length = {sc.name: args.duration or sc.simulation.duration for sc in scenarios}
    progress = Progress(sum(length[sc.name] * len(sc.variants) for sc in scenarios),
                         enabled=not args.no_progress and sys.stderr.isatty())
    entries: list[dict] = []
    code = 0
    with outputs:
        try:
            for sc in scenarios:
                out = outs[sc.name]
                runs: dict = {}
                dt = 1.0 / sc.simulation.control_rate
                rec = recorder(args, sc, outputs, out / "compare.rrd", list(sc.variants), None)
                try:
                    for v in sc.variants:
                        on_chunk = chain(progress.start(f"{sc.name} [{v}]", dt), log_to(rec, v))
                        arrow = record_file(args, sc, outputs, out / v / RECORD_FILE, v,
                                            record_signals(sc, v, loops[sc.name]))
                        try:
                            vr = run_variant(sc, v, seed=args.seed, duration=args.duration, on_chunk=on_chunk,
                                             keep_record=rec is not None,  # without a recording: bounded memory
                                             loop=loops[sc.name].pop(v, None), sinks=() if arrow is None else (arrow,))
                        finally:
                            if arrow is not None:
                                arrow.close()  # Ctrl-C too: the windows done, a whole Arrow file
                        progress.finish(length[sc.name])
                        runs[v] = vr
                        outputs.write_json(out / v / "metrics.json", vr.metrics)
                        error_file(outputs, out / v, vr)
                        log_run(rec, v, vr)
                        if not multi or vr.metrics["status"] != "completed":
                            progress.say(status_line(sc.name, v, vr.metrics), err=vr.metrics["status"] != "completed")
                except KeyboardInterrupt as exc:
                    partial = getattr(exc, "partial", None)
                    progress.close()
                    if partial is not None:
                        runs[partial.variant] = partial
                        outputs.write_json(out / partial.variant / "metrics.json", partial.metrics)
                        log_run(rec, partial.variant, partial)
                        print(f"{sc.name} [{partial.variant}]: interrupted at t = "
                              f"{partial.metrics['t_end']:.3f} s", file=sys.stderr)
                    if runs:
                        summary = compare_summary(sc, runs)
                        summary["status"] = "interrupted"
                        outputs.write_json(out / "compare.json", summary)
                        if rec is not None:
                            rec.finish(summary)
                        entries.append(robustness_entry(sc, summary, interrupted=True))
                    if rec is not None:
                        rec.close()
                    if multi and entries:
                        for f, text in robustness_files(entries).items():
                            outputs.write_text(top / f, text)
                    written = outputs.commit_partial()
                    if written:
                        print(f"partial results: {', '.join(str(p) for p in written)} "
                              "(previous results untouched)", file=sys.stderr)
                    print("interrupted", file=sys.stderr)
                    return EXIT_INTERRUPTED
                summary = compare_summary(sc, runs)
                checks = evaluate_checks(sc, summary)
                summary["checks"] = [{"metric": m, "passed": ok, "detail": d} for m, ok, d in checks]
                outputs.write_json(out / "compare.json", summary)
                if rec is not None:
                    rec.finish(summary)
                    rec.close()
                if multi:
                    entries.append(robustness_entry(sc, summary))
                else:
                    progress.close()
                    print(format_scenario(sc, summary, {n: r.metrics for n, r in runs.items()}, args.wide))
                if any(r.metrics["status"] in ("diverged", "failed") and sc.expect.status_for(n) != r.metrics["status"]
                       for n, r in runs.items()):
                    code = max(code, EXIT_DIVERGED)
                if args.check:
                    failed = [(m, d) for m, ok, d in checks if not ok]
                    for m, ok, d in checks:
                        if not multi:
                            print(_check_line(ok, m, d, args.wide))
                        elif not ok:
                            progress.say(_check_line(ok, f"{sc.name}: {m}", d, args.wide))
                    if failed:
                        progress.say(f"{sc.name}: {len(failed)} expectation(s) do not hold", err=True)
                        code = code or EXIT_CHECK
                    elif multi:
                        progress.say(f"{sc.name}: all {len(checks)} expectation(s) hold")
            if multi:
                for f, text in robustness_files(entries).items():
                    outputs.write_text(top / f, text)
        finally:
            progress.close()
    if multi:
        print()
        print(format_robustness(entries, args.wide))
        print(f"wrote {top}/<scenario>/compare.json for {len(scenarios)} scenarios")
        print(wrote(_robustness_targets(top)))
    else:
        print(wrote([t for t in outputs.targets if t.name in ("compare.json", "compare.rrd")]))
    return code

