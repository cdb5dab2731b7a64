"""What every command shares: the parser class and flag types, scenario loading and preflight, the
recording and status helpers of run and compare, and the exit codes.

Exit codes: 0 success; 1 ``compare --check`` found an expectation that does not hold; 2 bad input
(one line on stderr, nothing already written lost); 3 a run diverged or failed (a user's controller
raised: its traceback in error.txt beside the run's metrics); 4 an internal error (a bug:
traceback on stderr, nothing already written lost); 130 interrupted (Ctrl-C): partial results in
``*.partial.*`` files, the previous results untouched.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from .. import bounds
from ..errors import UserError
from ..names import shown
from ..output.files import DEFAULT_CONNECT_TIMEOUT, Outputs
from ..output.lock import Lock
from ..output.report import run_meta
from ..sweep import SCHEDULER_TIMEOUT_S, capped
from . import EXIT_INTERRUPTED

if TYPE_CHECKING:  # pragma: no cover
    from ..scenario.schema import Scenario

EXIT_CHECK, EXIT_USAGE, EXIT_DIVERGED, EXIT_INTERNAL = 1, 2, 3, 4

SCENARIO_HELP = "scenario TOML file, or the name of a shipped one (e.g. paper)"


class Parser(argparse.ArgumentParser):
    """argparse that reports bad flags as one line, exit 2, like every other user error."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise UserError(f"{self.prog}: {message}")


def add_command(subparsers: argparse._SubParsersAction, name: str, summary: str, description: str,
                run: Callable[[argparse.Namespace], int]) -> argparse.ArgumentParser:
    """A subcommand ``name`` (``summary`` in the command list, ``description`` atop its -h) that calls ``run``."""
    s = subparsers.add_parser(name, help=summary, description=description)
    s.set_defaults(func=run)
    return s


def flag_type(check: Callable[[str], object], what: str) -> Callable[[str], object]:
    """An argparse ``type``: ``check(text)`` or a one-line error saying what was expected."""
    def parse(text: str) -> object:
        try:
            return check(text)
        except (ValueError, OverflowError):
            raise argparse.ArgumentTypeError(f"must be {what}, got {shown(text)}") from None
    parse.__name__ = what
    return parse


def int_at_least(lo: int, hi: int | None = None) -> Callable[[str], int]:
    def check(text: str) -> int:
        v = int(text)
        if v < lo or (hi is not None and v > hi):
            raise ValueError
        return v
    return check


def float_where(ok: Callable[[float], bool]) -> Callable[[str], float]:
    def check(text: str) -> float:
        v = float(text)
        if not (math.isfinite(v) and ok(v)):
            raise ValueError
        return v
    return check


NON_NEGATIVE_INT = flag_type(int_at_least(0), "a non-negative integer")
SEED = NON_NEGATIVE_INT
POSITIVE_INT = flag_type(int_at_least(1), "a positive integer")
SECONDS = flag_type(float_where(lambda v: v > 0), "a positive number of seconds")
NON_NEGATIVE = flag_type(float_where(lambda v: v >= 0), "a non-negative number")
MAX_ANALYSIS_S = 3600.0  # --duration of the analyses (linear, plant-check, estimators): their arrays grow with it
ANALYSIS_SECONDS = flag_type(float_where(lambda v: 0 < v <= MAX_ANALYSIS_S),
                             f"a positive number of seconds up to {MAX_ANALYSIS_S:g}")
MAX_PIXELS = 8192  # a screenshot's side
PIXELS = flag_type(int_at_least(1, MAX_PIXELS), f"a whole number of pixels from 1 to {MAX_PIXELS}")
MAX_DELAY_TICKS = int(bounds.MAX_DELAY_TICKS.limit)  # as simulation.compute_delay_ticks allows
DELAY_TICKS = flag_type(int_at_least(0, MAX_DELAY_TICKS), f"a non-negative integer up to {MAX_DELAY_TICKS}")


def cluster_flags(s: argparse.ArgumentParser, unit: str, scheduler: bool = True) -> None:
    """--workers and --threads, a LocalCluster of W processes of T threads, one ``unit`` (a run, a trial) per
    thread at a time (sweep, tune, leaderboard); with ``scheduler``, --scheduler and --scheduler-timeout."""
    s.add_argument("--workers", type=POSITIVE_INT, metavar="W", help="local worker processes (default: one per core)")
    s.add_argument("--threads", type=POSITIVE_INT, metavar="T",
                   help=f"threads per worker process, one {unit} each at a time: W x T at once (default 1; docs/sweeps.md)")
    if scheduler:
        s.add_argument("--scheduler", metavar="ADDRESS", help="submit to a running Dask scheduler, tcp://HOST:PORT")
        s.add_argument("--scheduler-timeout", type=SECONDS, metavar="S", help="give up when the --scheduler has not "
                       f"answered after S seconds (default {SCHEDULER_TIMEOUT_S:g})")


def cluster_size(args: argparse.Namespace) -> tuple[int | None, int, float]:
    """(--workers, --threads, --scheduler-timeout) of :func:`cluster_flags`, checked (--workers or --threads with
    --scheduler, --scheduler-timeout without: one line) and capped (:func:`pantilt_mj.sweep.capped`)."""
    scheduler, timeout = getattr(args, "scheduler", None), getattr(args, "scheduler_timeout", None)
    if scheduler and (flag := next((f for f in ("workers", "threads") if getattr(args, f) is not None), None)):
        raise UserError(f"--{flag}: not with --scheduler (the running cluster has its own workers)")
    if timeout is not None and not scheduler:
        raise UserError("--scheduler-timeout: only with --scheduler")
    return capped("--workers", args.workers), capped("--threads", args.threads) or 1, timeout or SCHEDULER_TIMEOUT_S


class Progress:
    """A tqdm bar over simulated seconds on stderr (off when stderr is not a TTY, or with --no-progress)."""

    def __init__(self, total: float, enabled: bool) -> None:
        self.bar = None
        if enabled:
            from tqdm import tqdm

            self.bar = tqdm(total=round(total, 3), unit="sim s", file=sys.stderr, dynamic_ncols=True,
                            bar_format="{l_bar}{bar}| {n:.0f}/{total:.0f} sim s [{elapsed}<{remaining}]{postfix}")
        self.done = 0.0

    def start(self, what: str, dt: float) -> Callable[[object, int, int], None] | None:
        """The on_chunk callback of one run (None without a bar)."""
        if self.bar is None:
            return None
        self.bar.set_postfix_str(what)
        self._dt = dt

        def on_chunk(record: object, a: int, b: int) -> None:  # a run of T s has T·rate + 1 ticks: clamped
            self.bar.update(max(0.0, min((b - a) * self._dt, self.bar.total - self.bar.n)))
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


def progress_flag(s: argparse.ArgumentParser) -> None:
    s.add_argument("--no-progress", action="store_true",
                   help="no progress bar (it is off anyway when stderr is not a terminal)")


def run_flags(s: argparse.ArgumentParser) -> None:
    """The flags of the commands that run a scenario (run, compare)."""
    s.add_argument("--out", metavar="OUT", help="results folder; files go to OUT/<scenario>/ (default: runs)")
    s.add_argument("--seed", type=SEED, metavar="N",
                   help="seed of every random draw, a non-negative integer (default: the scenario's, usually 0)")
    s.add_argument("--duration", type=SECONDS, metavar="S",
                   help="run length in simulated seconds (default: the scenario's, 62.8 s for paper)")
    s.add_argument("--force", action="store_true",
                   help="replace existing results (only once the new ones are complete)")
    s.add_argument("--no-record", action="store_true",
                   help="write no Rerun recording (with --force, an old one beside the results is removed)")
    s.add_argument("--record-file", action=argparse.BooleanOptionalAction, default=None,
                   help="write record.arrow beside each run's metrics.json: every control tick, every record field "
                        "and controller signal, as the run goes (Arrow IPC, 8 bytes per column and tick; "
                        "docs/recording.md); default: the scenario's recording.record_file (off)")
    s.add_argument("--engine", choices=("compiled", "python"),
                   help="override simulation.engine: compiled (default) or python (the reference)")


def scenario_path(arg: str) -> Path:
    from ..library import resolve_scenario

    return resolve_scenario(arg)


def load(arg: str):  # noqa: ANN202 - a Scenario
    from ..scenario.schema import load_scenario

    return load_scenario(scenario_path(arg))


def out_top(args: argparse.Namespace) -> Path:
    """OUT: every scenario's results go to OUT/<scenario>/ (default runs/)."""
    top = Path(args.out) if args.out else Path("runs")
    try:
        if top.exists() and not top.is_dir():
            raise UserError(f"--out: {top} is a file, not a folder")
    except OSError as exc:  # a path too long for the file system
        raise UserError(f"--out: {shown(str(top), 80)}: {exc.strerror or exc}") from None
    return top


def lock(args: argparse.Namespace, folder: Path, what: str) -> None:
    """Hold ``folder``'s lock until the command ends (output/lock.py: a second writer is refused, exit 2)."""
    args.hold(Lock(folder, what))


def check_duration(args: argparse.Namespace, sc) -> None:  # noqa: ANN001
    """--duration must cover at least one control tick of the scenario, and at most what a run may hold."""
    from ..scenario.schema import run_ticks_problem

    rate = sc.simulation.control_rate
    if args.duration is not None and (problem := f"shorter than one control tick ({1 / rate:g} s), got "
                                      f"{args.duration:g}" if args.duration * rate < 1
                                      else run_ticks_problem(args.duration, rate)):
        raise UserError(f"--duration: {problem} (of {sc.path})")


def preflight(sc, variants: Sequence[str], args: argparse.Namespace, keep_record: bool) -> dict:  # noqa: ANN001
    """Build every variant's closed loop (model, overrides, events) before any output is touched; returns
    the loops of users' controllers, for the run to use (their class is built once per run). ``keep_record``:
    as the run will (:func:`pantilt_mj.runner.build_loop`; False allocates one window, whatever the duration)."""
    from ..runner import build_loop

    check_duration(args, sc)
    loops = {v: build_loop(sc, v, seed=args.seed, duration=args.duration, keep_record=keep_record) for v in variants}
    return {v: lp for v, lp in loops.items() if hasattr(lp.law, "sources")}


def check_viewer_flags(args: argparse.Namespace) -> None:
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


def exit_for(status: str) -> int:
    return EXIT_DIVERGED if status in ("diverged", "failed") else 0


def error_file(outputs: Outputs, out: Path, vr=None) -> None:  # noqa: ANN001 - a runner.VariantRun
    """A failed run's traceback goes to ``out/error.txt``; declared (as obsolete) before the run, written after."""
    if vr is None:
        outputs.discard(out / "error.txt")
    elif vr.result.traceback:
        outputs.write_text(out / "error.txt", vr.result.traceback)


def status_line(name: str, variant: str, metrics: dict) -> str:
    """``name [variant]: status``, with the time and reason when it did not complete."""
    st = metrics["status"]
    extra = f" at t = {metrics['t_end']:.3f} s: {metrics['reason']}" if st != "completed" else ""
    return f"{name} [{variant}]: {st}{extra}"


def print_status(name: str, variant: str, metrics: dict) -> None:
    completed = metrics["status"] == "completed"
    print(status_line(name, variant, metrics), file=sys.stdout if completed else sys.stderr)


def record_signals(sc, variant: str, loops: dict) -> tuple:  # noqa: ANN001
    """The signals ``variant``'s controller records: a user's from its loop (preflight built it), a built-in
    kind's as it declares them."""
    from ..control.base import KINDS

    return loops[variant].law.signals if variant in loops else KINDS[sc.controller_for(variant).kind].signals


def record_file_on(args: argparse.Namespace, sc) -> bool:  # noqa: ANN001
    """--record-file / --no-record-file, else the scenario's ``recording.record_file``."""
    return sc.recording.record_file if args.record_file is None else args.record_file


def record_file_meta(args: argparse.Namespace, sc, variant: str) -> dict[str, object]:  # noqa: ANN001
    """The run metadata of ``variant``'s record file: :func:`run_meta` and the control period dt (s)."""
    return {**run_meta(sc, variant, args.seed), "dt": repr(1.0 / sc.simulation.control_rate)}


def record_file(args: argparse.Namespace, sc, outputs: Outputs, path: Path, variant: str,  # noqa: ANN001
                signals: tuple):
    """The record file (:class:`pantilt_mj.output.record_file.RecordFile`) writing ``path``'s staged file, a
    batch per window of the run (None when it is off: :func:`record_file_on`). Close it before the command
    commits."""
    if not record_file_on(args, sc):
        return None
    from ..output.record_file import RecordFile
    from ..runner import window_ticks

    return RecordFile(outputs.stage(path), signals, record_file_meta(args, sc, variant),
                      batch_rows=window_ticks(sc), target=path)


def recorder(args: argparse.Namespace, sc, outputs: Outputs, path: Path, roots: list[str],  # noqa: ANN001
              variant: str | None):
    """A Rerun recorder writing ``path``'s staged file (None with --no-record)."""
    if args.no_record:
        return None
    import numpy as _np

    from ..plant.model import load_model, read_params
    from ..output.recording import Recorder
    from ..output.recording.writer import DEFAULT_CHUNK_SECONDS
    from ..scenario.schema import wrap

    try:
        model = load_model(sc.model_path(), sc.plant.overrides())
    except UserError as exc:
        raise wrap(sc.path, exc) from None
    true = read_params(model)
    live = getattr(args, "live", False)
    connect = getattr(args, "connect", None)
    meta = run_meta(sc, variant or ",".join(roots), args.seed)
    rec = Recorder(outputs.stage(path), model, roots=roots, meta=meta,
                   true_params={"J": _np.asarray(true.J), "Fs": _np.asarray(true.Fs)},
                   spawn=live, connect=connect, target=path,
                   duration=args.duration or sc.simulation.duration,
                   chunk_seconds=0.1 if (live or connect) else DEFAULT_CHUNK_SECONDS, rate_hz=sc.recording.rate_hz,
                   connect_timeout=getattr(args, "connect_timeout", DEFAULT_CONNECT_TIMEOUT))
    rec.streaming = bool(live or connect)
    return rec


def chain(*callbacks):  # noqa: ANN001, ANN202 - on_chunk(record, start, stop) callbacks
    cbs = [c for c in callbacks if c is not None]
    if not cbs:
        return None

    def on_chunk(record, start, stop):  # noqa: ANN001, ANN202
        for c in cbs:
            c(record, start, stop)
    return on_chunk


def streaming(rec) -> bool:  # noqa: ANN001
    return rec is not None and rec.streaming


def log_to(rec, root: str, always: bool = False):  # noqa: ANN001, ANN202
    """While streaming to a viewer (or ``always``: a run that keeps no record), log each ~0.1 s chunk as the
    loop produces it."""
    return (lambda record, a, b: rec.log_chunk(root, record, a, b)) if rec is not None and (
        always or streaming(rec)) else None


def log_run(rec, root: str, vr) -> None:  # noqa: ANN001
    """A finished (or partial) variant run into the recording: its record unless streamed, and its events."""
    if rec is None:
        return
    from ..sim.events import event_spans

    if not streaming(rec):
        if vr.record is not None:  # None: streamed (log_to always)
            rec.log_chunk(root, vr.record, 0, vr.record.size)  # one bulk write: cheaper than 0.1 s pieces
    rec.log_events(root, event_spans(vr.scenario))


def engine_override(sc: "Scenario", args: argparse.Namespace) -> "Scenario":
    """The scenario with ``--engine`` (when given) in place of its ``simulation.engine``."""
    if args.engine is not None:
        sc.simulation.engine = args.engine
    return sc


def declare_recording(outputs: Outputs, path: Path, no_record: bool) -> None:
    """An optional output (the recording, the record file) is an output; when it is off (``no_record``: --no-record,
    no record file) an old one beside the new results is made obsolete."""
    if no_record:
        outputs.discard(path)
    else:
        outputs.add(path)


def wrote(paths: Sequence[Path]) -> str:
    return "wrote " + ", ".join(str(p) for p in paths)

