"""The ``pantilt-mj`` command line: parse, validate, dispatch, print. No numerics here.

Exit codes: 0 success; 1 ``compare --check`` found an expectation that does
not hold; 2 bad input (one line on stderr, nothing already written lost);
3 a run diverged; 4 an internal error (a bug: traceback on stderr, nothing
already written lost); 130 interrupted (Ctrl-C): partial results in
``*.partial.*`` files, the previous results untouched.

Every output goes through one :class:`pantilt_mj.output.files.Outputs` transaction
per command: every input is checked first, then the results are staged beside
their targets and renamed into place together once the command is done.
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import sys
import traceback
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import UserError
from ..output.files import DEFAULT_CONNECT_TIMEOUT, Outputs
from ..output.report import format_attribution, format_robustness, format_tables, robustness_entry, robustness_files

if TYPE_CHECKING:  # pragma: no cover
    from ..scenario.schema import Scenario

EXIT_CHECK, EXIT_USAGE, EXIT_DIVERGED, EXIT_INTERNAL, EXIT_INTERRUPTED = 1, 2, 3, 4, 130

DESCRIPTION = """\
A MuJoCo testbed for Han & Unel's acceleration-based hybrid learning-adaptive
controller on a 2-DOF pan-tilt: does acceleration feedback (AFB) help, by how
much, and when does it stop helping?"""

EPILOG = """\
SCENARIO is a TOML file, or the name of a shipped one (e.g. 'paper', listed
below). Results go to OUT/<scenario>/ (default OUT: runs). 'pantilt-mj COMMAND -h'
describes each command.
Exit codes: 0 ok, 1 a --check expectation failed, 2 bad input (one line, nothing
written), 3 a run diverged, 4 internal error (a bug), 130 interrupted (partial
results in *.partial.* files, previous results untouched)."""


class _Parser(argparse.ArgumentParser):
    """argparse that reports bad flags as one line, exit 2, like every other user error."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise UserError(f"{self.prog}: {message}")


def _flag_type(check: Callable[[str], object], what: str) -> Callable[[str], object]:
    """An argparse ``type``: ``check(text)`` or a one-line error saying what was expected."""
    def parse(text: str) -> object:
        try:
            return check(text)
        except (ValueError, OverflowError):
            raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}") from None
    parse.__name__ = what
    return parse


def _int_at_least(lo: int) -> Callable[[str], int]:
    def check(text: str) -> int:
        v = int(text)
        if v < lo:
            raise ValueError
        return v
    return check


def _float_where(ok: Callable[[float], bool]) -> Callable[[str], float]:
    def check(text: str) -> float:
        v = float(text)
        if not (math.isfinite(v) and ok(v)):
            raise ValueError
        return v
    return check


SEED = _flag_type(_int_at_least(0), "a non-negative integer")
POSITIVE_INT = _flag_type(_int_at_least(1), "a positive integer")
SECONDS = _flag_type(_float_where(lambda v: v > 0), "a positive number of seconds")
NON_NEGATIVE = _flag_type(_float_where(lambda v: v >= 0), "a non-negative number")


def _scenario_path(arg: str) -> Path:
    from ..library import resolve_scenario

    return resolve_scenario(arg)


def _load(arg: str):  # noqa: ANN202 - a Scenario
    from ..scenario.schema import load_scenario

    return load_scenario(_scenario_path(arg))


def _top(args: argparse.Namespace) -> Path:
    """OUT: every scenario's results go to OUT/<scenario>/ (default runs/)."""
    top = Path(args.out) if args.out else Path("runs")
    if top.exists() and not top.is_dir():
        raise UserError(f"--out: {top} is a file, not a folder")
    return top


def _check_duration(args: argparse.Namespace, sc) -> None:  # noqa: ANN001
    """--duration must cover at least one control tick of the scenario."""
    if args.duration is not None and args.duration * sc.simulation.control_rate < 1:
        raise UserError(f"--duration: shorter than one control tick ({1 / sc.simulation.control_rate:g} s) "
                        f"of {sc.path}, got {args.duration:g}")


def _preflight(sc, variants: Sequence[str], args: argparse.Namespace) -> None:  # noqa: ANN001
    """Build every variant's closed loop (model, overrides, events) before any output is touched."""
    from ..runner import build_loop

    _check_duration(args, sc)
    for v in variants:
        build_loop(sc, v, seed=args.seed, duration=args.duration, keep_record=False)  # checks, allocates little


def _check_viewer_flags(args: argparse.Namespace) -> None:
    """--live needs a display to open a viewer on; --connect needs a Rerun URL."""
    if getattr(args, "live", False):
        from ..output.recording import display_problem

        problem = display_problem()
        if problem:
            raise UserError(f"--live: {problem}; stream to a running viewer with --connect URL, "
                            "or open the file afterwards with 'pantilt-mj view'")
    url = getattr(args, "connect", None)
    if url is not None:
        from urllib.parse import urlsplit

        parts = urlsplit(url)
        try:
            port = parts.port
        except ValueError:
            port = None
        if parts.scheme not in ("rerun", "rerun+http", "rerun+https") or not parts.hostname or port is None:
            raise UserError(f"--connect: not a Rerun viewer URL like rerun+http://127.0.0.1:9876/proxy, got {url!r}")
        from ..output.recording import viewer_problem

        problem = viewer_problem(url, args.connect_timeout)
        if problem:
            raise UserError(f"--connect: the viewer {problem} (--connect-timeout S waits longer)")


# -- plant ----------------------------------------------------------------
def cmd_plant(args: argparse.Namespace) -> int:
    from ..plant.dynamics import alpha_bounds, inverse_dynamics
    from ..plant.model import load_model, read_params, torque_limits
    from ..trajectory import PaperTrajectory

    model = load_model(args.model)
    p = read_params(model)
    traj = PaperTrajectory()
    T = traj.period
    t = 4 * T + np.linspace(0.0, T, 20000, endpoint=False)
    s = traj.sample(t)
    tau = inverse_dynamics(p, s.q, s.qd, s.qdd)
    lim = torque_limits(model)
    rows = [
        ("m1", "kg", p.m1), ("m2", "kg", p.m2), ("l1", "m", p.l1), ("l2", "m", p.l2),
        ("J pan", "kg·m²", p.J[0]), ("J tilt", "kg·m²", p.J[1]),
        ("Fs pan", "N·m", p.Fs[0]), ("Fs tilt", "N·m", p.Fs[1]),
        ("Fv pan", "N·m·s/rad", p.Fv[0]), ("Fv tilt", "N·m·s/rad", p.Fv[1]),
        ("torque limit pan", "N·m", lim[0]), ("torque limit tilt", "N·m", lim[1]),
        ("timestep", "s", model.opt.timestep),
    ]
    print(f"Plant {args.model or 'models/pan_tilt.xml'}")
    for name, unit, v in rows:
        print(f"  {name:<18} {v:>10.4g}  {unit}")
    rms = np.sqrt(np.mean(tau**2, axis=0))
    peak = np.max(np.abs(tau), axis=0)
    print("Torque the eq (42) trajectory needs on this plant (analytic model, one steady period):")
    print(f"  RMS  pan {rms[0]:.2f} N·m   tilt {rms[1]:.2f} N·m   (paper's runs: 7.49 and 2.00)")
    print(f"  peak pan {peak[0]:.2f} N·m   tilt {peak[1]:.2f} N·m")
    a = alpha_bounds(p, traj)
    print(f"  alpha of eq (18), margin 1.5: pan {a[0]:.2f} N·m   tilt {a[1]:.2f} N·m")
    return 0


# -- run / compare ----------------------------------------------------------
def _exit_for(status: str) -> int:
    return EXIT_DIVERGED if status == "diverged" else 0


def _status_line(name: str, variant: str, metrics: dict) -> str:
    """``name [variant]: status``, with the time and reason when it did not complete."""
    st = metrics["status"]
    extra = f" at t = {metrics['t_end']:.3f} s: {metrics['reason']}" if st != "completed" else ""
    return f"{name} [{variant}]: {st}{extra}"


def _print_status(name: str, variant: str, metrics: dict) -> None:
    completed = metrics["status"] == "completed"
    print(_status_line(name, variant, metrics), file=sys.stdout if completed else sys.stderr)


def _recorder(args: argparse.Namespace, sc, outputs: Outputs, path: Path, roots: list[str],  # noqa: ANN001
              variant: str | None):
    """A Rerun recorder writing ``path``'s staged file (None with --no-record)."""
    if args.no_record:
        return None
    import numpy as _np

    from ..plant.model import load_model, read_params
    from ..output.recording import Recorder
    from ..scenario.schema import wrap

    try:
        model = load_model(sc.model_path(), sc.plant.overrides())
    except UserError as exc:
        raise wrap(sc.path, exc) from None
    true = read_params(model)
    live = getattr(args, "live", False)
    connect = getattr(args, "connect", None)
    meta = {"scenario": sc.name, "scenario_file": str(sc.path), "scenario_text": sc.text,
            "variant": variant or ",".join(roots),
            "seed": sc.simulation.seed if args.seed is None else args.seed}
    rec = Recorder(outputs.stage(path), model, roots=roots, meta=meta,
                   true_params={"J": _np.asarray(true.J), "Fs": _np.asarray(true.Fs)},
                   spawn=live, connect=connect, target=path,
                   duration=args.duration or sc.simulation.duration,
                   chunk_seconds=0.1 if (live or connect) else 2.0, rate_hz=sc.recording.rate_hz,
                   connect_timeout=getattr(args, "connect_timeout", DEFAULT_CONNECT_TIMEOUT))
    rec.streaming = bool(live or connect)
    return rec


def _chain(*callbacks):  # noqa: ANN001, ANN202 - on_chunk(record, start, stop) callbacks
    cbs = [c for c in callbacks if c is not None]
    if not cbs:
        return None

    def on_chunk(record, start, stop):  # noqa: ANN001, ANN202
        for c in cbs:
            c(record, start, stop)
    return on_chunk


def _streaming(rec) -> bool:  # noqa: ANN001
    return rec is not None and rec.streaming


def _log_to(rec, root: str, always: bool = False):  # noqa: ANN001, ANN202
    """While streaming to a viewer (or ``always``: a run that keeps no record), log each ~0.1 s chunk as the
    loop produces it."""
    return (lambda record, a, b: rec.log_chunk(root, record, a, b)) if rec is not None and (
        always or _streaming(rec)) else None


def _log_run(rec, root: str, vr) -> None:  # noqa: ANN001
    """A finished (or partial) variant run into the recording: its record unless streamed, and its events."""
    if rec is None:
        return
    from ..sim.events import event_spans

    if not _streaming(rec) and vr.record is not None:
        rec.log_chunk(root, vr.record, 0, vr.record.size)  # one bulk write: cheaper than 0.1 s pieces
    rec.log_events(root, event_spans(vr.scenario))


def _engine_override(sc: "Scenario", args: argparse.Namespace) -> "Scenario":
    """The scenario with ``--engine`` (when given) in place of its ``simulation.engine``."""
    if args.engine is not None:
        sc.simulation.engine = args.engine
    return sc


def _declare_recording(outputs: Outputs, path: Path, no_record: bool) -> None:
    """The recording is an output; under --no-record an old one beside the new results is made obsolete."""
    if no_record:
        outputs.discard(path)
    else:
        outputs.add(path)


def _wrote(paths: Sequence[Path]) -> str:
    return "wrote " + ", ".join(str(p) for p in paths)


def _headline(metrics: dict) -> str:
    """The run's Table 1-2 figures per axis, one line."""
    def fig(x: float | None, unit: str) -> str:
        return "n/a" if x is None else f"{x:.4g}{unit}"
    return "  " + "; ".join(f"{a}: RMS e {fig(x['rms_e_deg'], '°')}, worst e {fig(x['worst_e_deg'], '°')}, "
                            f"RMS τ {fig(x['rms_tau'], ' N·m')}" for a, x in metrics["axes"].items())


def _check_room(args: argparse.Namespace, sc, out: Path, roots: int) -> None:  # noqa: ANN001
    """Say what a long run will cost, and refuse a recording the disk cannot hold, before anything is written."""
    from ..output.files import room_problem
    from ..output.recording import recording_bytes
    from ..runner import run_seconds

    duration = args.duration or sc.simulation.duration
    size = 0 if args.no_record else recording_bytes(roots, duration, sc.simulation.control_rate, sc.recording.rate_hz)
    wall = roots * run_seconds(duration, sc.simulation.engine)
    if size > LARGE_RECORDING_BYTES or wall > LONG_RUN_SECONDS:
        what = f"about {size / 1e6:,.0f} MB of recording, " if size else ""
        print(f"{sc.name}: {duration:g} s simulated: {what}about {_span(wall)} (estimates)", file=sys.stderr)
    if size:
        folder = next((p for p in (out, *out.parents) if p.exists()), Path("."))
        room = room_problem(folder, size)
        if room:
            raise UserError(f"--duration: a {duration:g} s recording of {sc.path} needs about {size / 1e6:,.0f} MB "
                            f"({room}); use --no-record, a shorter --duration or a lower recording.rate_hz")


def _span(seconds: float) -> str:
    """A wall-clock estimate in words."""
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    if seconds < 2 * 86400:
        return f"{seconds / 3600:.1f} h"
    return f"{seconds / 86400 / 365.25:.3g} years" if seconds > 365 * 86400 else f"{seconds / 86400:.0f} days"


# a run bigger or longer than these says so before it starts (bytes; wall-clock seconds)
LARGE_RECORDING_BYTES, LONG_RUN_SECONDS = 200_000_000, 60.0


def cmd_run(args: argparse.Namespace) -> int:
    from ..runner import run_variant

    sc = _engine_override(_load(args.scenario), args)
    variant = args.variant or next(iter(sc.variants))
    if variant not in sc.variants:
        raise UserError(f"--variant: {variant!r} is not in {sc.path} (has {', '.join(sc.variants)})")
    _check_viewer_flags(args)
    _preflight(sc, [variant], args)
    out = _top(args) / sc.name / variant
    _check_room(args, sc, out, 1)
    outputs = Outputs(force=args.force)
    outputs.add(out / "metrics.json")
    _declare_recording(outputs, out / "run.rrd", args.no_record)
    duration = args.duration or sc.simulation.duration
    progress = _Progress(duration, enabled=not args.no_progress and sys.stderr.isatty())
    with outputs:
        rec = _recorder(args, sc, outputs, out / "run.rrd", ["run"], variant)
        try:
            try:
                vr = run_variant(sc, variant, seed=args.seed, duration=args.duration, keep_record=False,
                                 on_chunk=_chain(_log_to(rec, "run", always=True),
                                                 progress.start(variant, 1.0 / sc.simulation.control_rate)))
            except KeyboardInterrupt as exc:
                progress.close()
                partial = getattr(exc, "partial", None)  # runner.RunInterrupted: the run up to Ctrl-C
                if partial is None:
                    raise
                outputs.write_json(out / "metrics.json", partial.metrics)
                _log_run(rec, "run", partial)
                if rec is not None:
                    rec.finish(partial.metrics)
                written = outputs.commit_partial()
                print(f"{sc.name} [{variant}]: interrupted at t = {partial.metrics['t_end']:.3f} s; "
                      f"{_wrote(written)} (previous results untouched)", file=sys.stderr)
                print(_headline(partial.metrics), file=sys.stderr)
                print("interrupted", file=sys.stderr)
                return EXIT_INTERRUPTED
            progress.close()
            outputs.write_json(out / "metrics.json", vr.metrics)
            _log_run(rec, "run", vr)
            if rec is not None:
                rec.finish(vr.metrics)
        finally:
            progress.close()
            if rec is not None:
                rec.close()
    _print_status(sc.name, variant, vr.metrics)
    print(_headline(vr.metrics))
    print(_wrote(outputs.targets))
    return _exit_for(vr.metrics["status"])


class _Progress:
    """A tqdm bar over simulated seconds on stderr (off when stderr is not a TTY, or with --no-progress)."""

    def __init__(self, total: float, enabled: bool) -> None:
        self.bar = None
        if enabled:
            from tqdm import tqdm

            self.bar = tqdm(total=round(total, 3), unit="sim s", file=sys.stderr, dynamic_ncols=True,
                            bar_format="{l_bar}{bar}| {n:.0f}/{total:.0f} sim s [{elapsed}<{remaining}]{postfix}")
        self.done = 0.0

    def start(self, what: str, dt: float) -> "Callable[[object, int, int], None] | None":
        """The on_chunk callback of one run (None without a bar)."""
        if self.bar is None:
            return None
        self.bar.set_postfix_str(what)
        self._dt = dt

        def on_chunk(record: object, a: int, b: int) -> None:
            self.bar.update((b - a) * self._dt)
        return on_chunk

    def finish(self, seconds: float) -> None:
        """One run is over: the bar moves to where it would have been had it run its whole length."""
        self.done += seconds
        if self.bar is not None:
            self.bar.n = round(self.done, 3)
            self.bar.refresh()

    def say(self, text: str, err: bool = False) -> None:
        f = sys.stderr if err else sys.stdout
        if self.bar is None:
            print(text, file=f)
        else:
            self.bar.write(text, file=f)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def _print_scenario(sc: object, summary: dict, runs: dict, out: Path) -> None:
    """The single-scenario report: Tables 1-2, learning curves, estimates."""
    labels = {k: (v.label or k) for k, v in sc.variants.items()}  # type: ignore[attr-defined]
    print(f"\n{sc.name}: {sc.description}\n" if sc.description else f"\n{sc.name}\n")  # type: ignore[attr-defined]
    print(format_tables(summary, labels))
    if "attribution" in summary:
        print(format_attribution(summary["attribution"]) + "\n")
    for name, r in runs.items():
        lc = ", ".join(f"{x:.3f}" for x in r.metrics["axes"]["pan"]["rms_e_deg_per_period"])
        lt = ", ".join(f"{x:.3f}" for x in r.metrics["axes"]["tilt"]["rms_e_deg_per_period"])
        print(f"learning curve {labels[name]}: RMS e per period (deg) pan [{lc}]  tilt [{lt}]")
    for name, r in runs.items():
        ax = r.metrics["axes"]
        if r.metrics.get("controller", "hybrid") not in ("hybrid", "adaptive"):
            continue  # a controller without adaptive estimates
        j = " ".join(f"{a}: J^ {ax[a]['J_hat'] if ax[a]['J_hat'] is None else round(ax[a]['J_hat'], 3)}"
                     f" (true {ax[a]['J_true']:g}), Fs^ {ax[a]['Fs_hat']:.3f} (true {ax[a]['Fs_true']:g})"
                     for a in ax)
        print(f"estimates {labels[name]}: {j}")


def _robustness_targets(top: Path) -> list[Path]:
    return [top / "robustness.csv", top / "robustness.json"]


def cmd_compare(args: argparse.Namespace) -> int:
    from ..runner import compare_summary, evaluate_checks, run_variant

    scenarios = [_engine_override(_load(p), args) for p in args.scenario]  # validate every file before running any
    names = [sc.name for sc in scenarios]
    if len(set(names)) != len(names):
        raise UserError(f"scenario names must be unique in one compare, got {names}")
    for sc in scenarios:
        _preflight(sc, list(sc.variants), args)
    multi = len(scenarios) > 1
    top = _top(args)
    outs = {sc.name: top / sc.name for sc in scenarios}
    outputs = Outputs(force=args.force)
    for sc in scenarios:
        out = outs[sc.name]
        outputs.add(out / "compare.json", *(out / v / "metrics.json" for v in sc.variants))
        _declare_recording(outputs, out / "compare.rrd", args.no_record)
    if multi:
        outputs.add(*_robustness_targets(top))
    length = {sc.name: args.duration or sc.simulation.duration for sc in scenarios}
    progress = _Progress(sum(length[sc.name] * len(sc.variants) for sc in scenarios),
                         enabled=not args.no_progress and sys.stderr.isatty())
    entries: list[dict] = []
    code = 0
    with outputs:
        try:
            for sc in scenarios:
                out = outs[sc.name]
                runs: dict = {}
                dt = 1.0 / sc.simulation.control_rate
                rec = _recorder(args, sc, outputs, out / "compare.rrd", list(sc.variants), None)
                try:
                    for v in sc.variants:
                        on_chunk = _chain(progress.start(f"{sc.name} [{v}]", dt), _log_to(rec, v))
                        vr = run_variant(sc, v, seed=args.seed, duration=args.duration, on_chunk=on_chunk,
                                         keep_record=rec is not None)  # without a recording: bounded memory
                        progress.finish(length[sc.name])
                        runs[v] = vr
                        outputs.write_json(out / v / "metrics.json", vr.metrics)
                        _log_run(rec, v, vr)
                        if not multi or vr.metrics["status"] != "completed":
                            progress.say(_status_line(sc.name, v, vr.metrics), err=vr.metrics["status"] != "completed")
                except KeyboardInterrupt as exc:
                    partial = getattr(exc, "partial", None)
                    progress.close()
                    if partial is not None:
                        runs[partial.variant] = partial
                        outputs.write_json(out / partial.variant / "metrics.json", partial.metrics)
                        _log_run(rec, partial.variant, partial)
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
                    _print_scenario(sc, summary, runs, out)
                if any(r.metrics["status"] == "diverged" and sc.expect.status_for(n) != "diverged"
                       for n, r in runs.items()):
                    code = max(code, EXIT_DIVERGED)
                if args.check:
                    failed = [(m, d) for m, ok, d in checks if not ok]
                    for m, ok, d in checks:
                        if not multi:
                            print(f"  check {'ok  ' if ok else 'FAIL'} {m}: {d}")
                        elif not ok:
                            progress.say(f"  check FAIL {sc.name}: {m}: {d}")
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
        print(format_robustness(entries))
        print(f"wrote {top}/<scenario>/compare.json for {len(scenarios)} scenarios, "
              + ", ".join(str(t) for t in _robustness_targets(top)))
    else:
        print(_wrote([t for t in outputs.targets if t.name in ("compare.json", "compare.rrd")]))
    return code


def _existing_rrd(path: str) -> Path:
    """A recording that exists and reads as a whole Rerun file (one-line error otherwise, in seconds)."""
    from ..output.recording import check_recording

    p = Path(path)
    check_recording(p)
    return p


def cmd_view(args: argparse.Namespace) -> int:
    from ..output.recording import display_problem, view

    rrd = _existing_rrd(args.path)
    problem = display_problem()
    if problem:
        raise UserError(f"view: {problem}; 'pantilt-mj screenshot {args.path} OUT.png' renders it headless")
    view(rrd)
    return 0


def cmd_screenshot(args: argparse.Namespace) -> int:
    from ..output.recording import screenshot

    png = Path(args.png)
    if png.suffix.lower() != ".png":
        raise UserError(f"{png}: the screenshot must end in .png")
    outputs = Outputs(force=True)  # a figure is meant to be remade (README's docs/screenshot.png)
    outputs.add(png)
    rrd = _existing_rrd(args.rrd)
    with outputs:
        views = screenshot(rrd, outputs.stage(png), width=args.width, height=args.height)
    print(f"wrote {png} ({len(views)} views)")
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    from ..output.plot import learning_curves

    png = Path(args.png)
    if png.suffix.lower() != ".png":
        raise UserError(f"{png}: the plot must end in .png")
    variants = [v for v in args.variants.split(",") if v] if args.variants else None
    with Outputs(force=args.force) as outputs:
        outputs.add(png)
        names = learning_curves(Path(args.compare_json), outputs.stage(png), variants=variants)
    print(f"wrote {png} ({', '.join(names)})")
    return 0


def cmd_gains(args: argparse.Namespace) -> int:
    from ..control.hybrid import LawConfig, gain_check

    sc = _load(args.scenario)
    for v, var in sc.variants.items():
        if sc.controller_for(v).kind != "hybrid":
            print(f"[{v}] {var.label}: controller kind {sc.controller_for(v).kind!r}, condition (33) is the hybrid "
                  "law's; skipped")
            continue
        cfg = LawConfig(**sc.controller_for(v).law_kwargs(), afb=var.afb)
        print(f"[{v}] {var.label}")
        print(gain_check(cfg).format())
    return 0


def cmd_validate(args: argparse.Namespace) -> int:
    from ..runner import build_loop

    failed = 0
    for p in args.files:
        try:
            sc = _load(p)
            for v in sc.variants:
                build_loop(sc, v)  # builds plant, observer and law, and compiles the events over the whole run
        except UserError as exc:  # report every bad file, not just the first
            print(f"error: {exc}", file=sys.stderr)
            failed += 1
            continue
        n = len(sc.events)
        print(f"{p}: ok ({', '.join(sc.variants)}" + (f"; {n} event{'s' * (n != 1)}" if n else "") + ")")
    if failed and len(args.files) > 1:
        print(f"{failed} of {len(args.files)} files do not validate", file=sys.stderr)
    return EXIT_USAGE if failed else 0


def cmd_estimators(args: argparse.Namespace) -> int:
    from ..sensing.encoder import EncoderConfig
    from ..sensing.estimators import estimator_report, format_report

    rep = estimator_report(encoder_config=EncoderConfig(counts_per_rev=args.counts_per_rev,
                                                        noise_counts=args.noise_counts),
                           duration=args.duration, seed=args.seed)
    print(format_report(rep))
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    from ..sweep.engine import execute
    from ..sweep.spec import load_sweep
    from ..sweep.store import open_store

    if args.workers is not None and args.scheduler:
        raise UserError("--workers: not with --scheduler (the running cluster has its own workers)")
    sweep = load_sweep(args.sweep)  # every point validated before anything runs
    out = Path(args.out) if args.out else Path("runs") / "sweeps" / Path(args.sweep).stem
    store = open_store(out, sweep, resume=args.resume, force=args.force)
    try:
        execute(sweep, store, workers=args.workers, scheduler=args.scheduler, progress=not args.no_progress)
    except UserError:
        store.discard_if_empty()  # e.g. no scheduler at --scheduler: leave no empty store behind
        raise
    except KeyboardInterrupt:
        where = store.close()
        print(f"interrupted: {len(store.done)} of {store.manifest['rows_expected']} rows kept in {where} "
              f"(--resume{' --force' if where != out else ''} continues)", file=sys.stderr)
        return EXIT_INTERRUPTED
    from ..sweep.report import print_report

    print_report(store.close())
    return 0


def cmd_sweep_report(args: argparse.Namespace) -> int:
    from ..sweep.report import print_report

    print_report(Path(args.dir))
    return 0


def cmd_plant_check(args: argparse.Namespace) -> int:
    import json

    from ..analysis.plantcheck import format_plant_check, plant_check

    sc = _load(args.scenario)
    res = plant_check(sc, args.variant, duration=args.duration, speed_s=args.speed_seconds)
    print(json.dumps(res, indent=1) if args.json else format_plant_check(res))
    return 0


def cmd_linear(args: argparse.Namespace) -> int:
    import json

    from ..analysis.linear import format_report, parse_j_hat, parse_z_norm, report, to_json, write_png
    from ..scenario.schema import wrap

    sc = _load(args.scenario)
    variant = args.variant or next(iter(sc.variants))
    if variant not in sc.variants:
        raise UserError(f"--variant: {variant!r} is not in {sc.path} (has {', '.join(sc.variants)})")
    z_norm, j_hat = parse_z_norm(args.z_norm), (None if args.j_hat is None else parse_j_hat(args.j_hat))
    png = _top(args) / sc.name / "linear.png"
    with Outputs(force=args.force) as outputs:
        outputs.add(png)
        try:
            rep = report(sc, variant, z_norm, j_hat, args.delay_ticks, args.duration)
        except UserError as exc:
            raise wrap(sc.path, exc) from None
        write_png(rep["axes"], outputs.stage(png), f"{sc.name} [{variant}]: linearised closed loop per axis")
    out = to_json(rep) | {"png": str(png)}
    print(json.dumps(out, indent=2, allow_nan=False) if args.json else f"{format_report(rep)}\nwrote {png}")
    return 0


def _shipped_names() -> str:
    from ..library import shipped_scenarios

    return ", ".join(shipped_scenarios()) or "none found"


def build_parser() -> argparse.ArgumentParser:
    import textwrap

    shipped = textwrap.fill(f"Shipped scenarios: {_shipped_names()}.", 80)
    p = _Parser(prog="pantilt-mj", description=DESCRIPTION, epilog=f"{EPILOG}\n{shipped}",
                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser, metavar="COMMAND")

    def command(name: str, summary: str, description: str) -> argparse.ArgumentParser:
        return sub.add_parser(name, help=summary, description=description)

    s = command("plant", "print the plant's parameters and the torque eq (42) needs",
                "Print the MJCF plant's parameters (masses, lengths, motor inertia, friction, torque limits, "
                "timestep) and the torque the paper's trajectory eq (42) needs on it.")
    s.add_argument("--model", metavar="MJCF", help="model file (default: the shipped models/pan_tilt.xml)")
    s.set_defaults(func=cmd_plant)

    scenario_help = "scenario TOML file, or the name of a shipped one (e.g. paper)"

    def progress_flag(s: argparse.ArgumentParser) -> None:
        s.add_argument("--no-progress", action="store_true",
                       help="no progress bar (it is off anyway when stderr is not a terminal)")

    def run_flags(s: argparse.ArgumentParser) -> None:
        s.add_argument("--out", metavar="OUT", help="results folder; files go to OUT/<scenario>/ (default: runs)")
        s.add_argument("--seed", type=SEED, metavar="N",
                       help="seed of every random draw, a non-negative integer (default: the scenario's, usually 0)")
        s.add_argument("--duration", type=SECONDS, metavar="S",
                       help="run length in simulated seconds (default: the scenario's, 62.8 s for paper)")
        s.add_argument("--force", action="store_true",
                       help="replace existing results (only once the new ones are complete)")
        s.add_argument("--no-record", action="store_true",
                       help="write no Rerun recording (with --force, an old one beside the results is removed)")
        s.add_argument("--engine", choices=("compiled", "python"),
                       help="override simulation.engine: compiled (default) or python (the reference)")

    s = command("run", "run one variant of a scenario",
                "Run one controller variant of a scenario; write OUT/<scenario>/<variant>/metrics.json and "
                "run.rrd (a Rerun recording).")
    s.add_argument("scenario", metavar="SCENARIO", help=scenario_help)
    s.add_argument("--variant", metavar="V", help="variant name (default: the scenario's first, afb for paper)")
    s.add_argument("--live", action="store_true",
                   help="spawn a Rerun viewer and stream while running (needs a display; the file is still written)")
    s.add_argument("--connect-timeout", type=SECONDS, default=DEFAULT_CONNECT_TIMEOUT, metavar="S",
                   help=f"give up when the viewer (--connect, --live) does not answer within S seconds "
                   f"(default {DEFAULT_CONNECT_TIMEOUT:g})")
    progress_flag(s)
    s.add_argument("--connect", metavar="URL",
                   help="also stream to a running Rerun viewer, e.g. rerun+http://127.0.0.1:9876/proxy")
    run_flags(s)
    s.set_defaults(func=cmd_run)

    s = command("compare", "run every variant and print Tables 1-2 (several scenarios: the robustness table)",
                "Run every variant of each scenario; print the paper's Tables 1-2 with our figures and ratios; "
                "write OUT/<scenario>/compare.json, compare.rrd and <variant>/metrics.json. Several scenarios "
                "also give the robustness table, OUT/robustness.csv and .json.")
    s.add_argument("scenario", nargs="+", metavar="SCENARIO", help=scenario_help)
    s.add_argument("--check", action="store_true", help="exit 1 when the scenario's [expect] does not hold")
    progress_flag(s)
    run_flags(s)
    s.set_defaults(func=cmd_compare)

    s = command("view", "open a recording in the Rerun viewer",
                "Open a .rrd recording in the Rerun viewer (needs a display: X11 or Wayland on Linux).")
    s.add_argument("path", metavar="RRD", help="a recording written by run or compare")
    s.set_defaults(func=cmd_view)

    s = command("screenshot", "render a recording in the headless viewer and save a PNG",
                "Render a recording in a headless Rerun viewer at the end of its run and save a PNG. Needs a "
                "GPU or software Vulkan (Debian/Ubuntu: apt-get install mesa-vulkan-drivers).")
    s.add_argument("rrd", metavar="RRD", help="a recording written by run or compare")
    s.add_argument("png", metavar="PNG", help="image to write (replaced if it exists)")
    s.add_argument("--width", type=POSITIVE_INT, default=1600, metavar="PX", help="image width, pixels (default 1600)")
    s.add_argument("--height", type=POSITIVE_INT, default=900, metavar="PX", help="image height, pixels (default 900)")
    s.set_defaults(func=cmd_screenshot)

    s = command("plot", "learning curves (RMS e and RMS τ per period) of a finished compare, as a PNG",
                "Draw each variant's RMS position error and RMS torque per period, per axis, from a compare.json "
                "written by compare (no simulation); e.g. docs/paper_60.png from runs/paper_60/compare.json.")
    s.add_argument("compare_json", metavar="COMPARE_JSON", help="a compare.json written by compare")
    s.add_argument("png", metavar="PNG", help="image to write")
    s.add_argument("--variants", metavar="A,B", help="comma-separated variant names (default: all)")
    s.add_argument("--force", action="store_true", help="replace an existing PNG")
    s.set_defaults(func=cmd_plot)

    s = command("gains", "check the sufficient condition (33)",
                "Check the paper's sufficient stability condition (33) for each variant's gains, term by term.")
    s.add_argument("scenario", metavar="SCENARIO", help=scenario_help)
    s.set_defaults(func=cmd_gains)

    s = command("validate", "check scenario files without running them",
                "Check scenario files (schema, plant overrides, events over the whole run) without running "
                "them; every file is checked and each error reported; exit 2 if any fails.")
    s.add_argument("files", nargs="+", metavar="SCENARIO", help=scenario_help)
    s.set_defaults(func=cmd_validate)

    s = command("sweep", "run a sweep file's points on Dask and report the paired statistics",
                "Run every (point, variant, seed) of a sweep file on a Dask cluster (a LocalCluster on the "
                "loopback interface by default), store the rows in DIR (a Parquet dataset), and print the "
                "paired statistics of each variant against the baseline (docs/sweeps.md).")
    s.add_argument("sweep", metavar="SWEEP", help="sweep TOML file")
    s.add_argument("--out", metavar="DIR", help="store folder (default runs/sweeps/<sweep file stem>)")
    s.add_argument("--workers", type=POSITIVE_INT, metavar="N",
                   help="local worker processes, one run each at a time (default: one per core)")
    s.add_argument("--scheduler", metavar="ADDRESS", help="submit to a running Dask scheduler, tcp://HOST:PORT")
    s.add_argument("--resume", action="store_true", help="run only the rows the store is missing")
    s.add_argument("--force", action="store_true", help="replace the store (only once the new sweep is complete)")
    progress_flag(s)
    s.set_defaults(func=cmd_sweep)

    s = command("sweep-report", "statistics, report.json/.csv and pictures of a sweep store",
                "Print the paired statistics of a sweep store and write DIR/report.json, report.csv and PNGs.")
    s.add_argument("dir", metavar="DIR", help="a store written by sweep")
    s.set_defaults(func=cmd_sweep_report)

    s = command("plant-check", "MuJoCo's friction against an independent Coulomb reference on a run's torque",
                "Run a variant, replay its recorded torque open-loop in 0.5 s windows through MuJoCo (several "
                "friction solver settings) and through the reference plant (eq 5 with ideal stick-slip friction, "
                "solve_ivp with events), and report position, velocity and stop-time differences, a stick test's "
                "creep and each setting's loop speed (models/README.md). Prints; writes nothing.")
    s.add_argument("scenario", metavar="SCENARIO", help=scenario_help)
    s.add_argument("--variant", metavar="V", help="variant whose torque is replayed (default afb_desired, else the first)")
    s.add_argument("--json", action="store_true", help="print everything (per window, per stop) as JSON")
    s.add_argument("--duration", type=SECONDS, metavar="S", help="override the run length, s")
    s.add_argument("--speed-seconds", type=NON_NEGATIVE, default=5.0, metavar="S",
                   help="simulated seconds of the closed loop timed per setting (0: skip; default 5)")
    s.set_defaults(func=cmd_plant_check)

    s = command("linear", "the closed loop linearised per axis: critical J^, learning gain, sensitivity",
                "Linearise the closed loop per axis at the control rate, discretised like the code (plant inertia "
                "at the trajectory's mean pose, viscous friction, the observer, the law's gains; dry friction and "
                "adaptation left out). Report the poles as J^ varies, the critical J^, the learning memory's gain "
                "per period and the sensitivity peak; write OUT/<scenario>/linear.png.")
    s.add_argument("scenario", metavar="SCENARIO", help=scenario_help)
    s.add_argument("--variant", metavar="V", help="variant name (default: the scenario's first)")
    s.add_argument("--json", action="store_true", help="print the report as JSON")
    s.add_argument("--out", metavar="OUT", help="results folder; linear.png goes to OUT/<scenario>/ (default: runs)")
    s.add_argument("--force", action="store_true", help="replace an existing linear.png")
    s.add_argument("--z-norm", default="0", metavar="X",
                   help="operating point ||Z|| of kappa delta^2 (eq 21), a non-negative number or 'run' (default 0)")
    s.add_argument("--j-hat", metavar="PAN,TILT",
                   help="J^ (kg m^2) to evaluate at, or 'run' (default: the scenario's phi0)")
    s.add_argument("--delay-ticks", type=_flag_type(_int_at_least(0), "a non-negative integer"), metavar="N",
                   help="computation delay, ticks (default simulation.compute_delay_ticks, or 0)")
    s.add_argument("--duration", type=SECONDS, metavar="S",
                   help="length of the run that 'run' values need, s (default: the scenario's)")
    s.set_defaults(func=cmd_linear)

    s = command("estimators", "CHGO against finite differences on the eq (42) trajectory",
                "Drive the encoder and each velocity/acceleration estimator (the cascaded high-gain observer, "
                "finite differences) with the true eq (42) trajectory, no plant; report their errors and lags.")
    s.add_argument("--counts-per-rev", type=POSITIVE_INT, default=16384, metavar="N",
                   help="encoder counts per revolution (default 16384)")
    s.add_argument("--noise-counts", type=NON_NEGATIVE, default=0.0, metavar="C",
                   help="standard deviation of the encoder noise, counts (default 0)")
    s.add_argument("--duration", type=_flag_type(_float_where(lambda v: v > 3.0), "a number of seconds above 3"),
                   default=30.0, metavar="S", help="length, s (default 30; the report's window starts at 3 s)")
    s.add_argument("--seed", type=SEED, default=0, metavar="N", help="encoder noise seed (default 0)")
    s.set_defaults(func=cmd_estimators)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    os.environ.setdefault("RUST_LOG", "off")  # rerun-sdk's own log lines; its errors reach us as exceptions
    if hasattr(signal, "SIGXFSZ"):  # a file size limit: get EFBIG (one-line error) rather than being killed
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    try:
        args = build_parser().parse_args(argv)
        return args.func(args)
    except UserError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # output piped into `head` and the like
        sys.stderr.close()
        return 0
    except Exception:  # noqa: BLE001 - a bug: say so, with its traceback, and keep exit 1 for --check
        traceback.print_exc()
        print("error: internal error (a bug in pantilt-mj; the traceback is above); nothing already "
              "written was replaced", file=sys.stderr)
        return EXIT_INTERNAL

