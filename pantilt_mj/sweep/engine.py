"""The sweep engine: every (point, variant, seed) as one task on a Dask distributed cluster.

By default a ``LocalCluster`` on the loopback interface with one single-threaded
worker process per core (``threads`` per worker on request); ``scheduler`` submits
to a running cluster instead. One task is one run of one variant on a worker
thread: MuJoCo's ``mjcb_control`` is process-global, so runs on one worker's
threads pass :data:`pantilt_mj.sweep.gate.GATE` (compiled-engine runs together,
a Python-engine run alone). At most a small window of tasks is in flight (a few per worker thread), so a 100 000-point
sweep never holds 100 000 futures. Workers return flat rows; the client
stores them as they arrive (:mod:`pantilt_mj.sweep.store`).

The point's scenario is the base file's TOML table with the point's overrides,
validated by the same :class:`~pantilt_mj.scenario.schema.Scenario` model and run by
the same :func:`pantilt_mj.runner.run_variant` as ``pantilt-mj run``, so a
point's metrics equal that command's to the bit.

Failures are rows, bugs are not: a run's own failure (it diverged, a user's
controller failed, a value the model refuses: a :class:`UserError`) is a row
with its status and reason, and so is a task that kills its workers (Dask's
``KilledWorker``); any other exception is a bug in this code and ends the
sweep with its traceback, after the rows already received are stored.
Dask's own log lines while the cluster shuts down (a worker's
``CommClosedError`` as the scheduler goes away) are silenced, but only
once every result is in or the sweep is being stopped.
"""

from __future__ import annotations

import logging
import math
import os
import signal
import sys
import threading
import time
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from ..errors import DiskFull, UserError, no_room
from ..plant.model import JOINTS
from . import SCHEDULER_TIMEOUT_S
from .gate import run_gated
from .spec import Point, Sweep
from .store import METRICS, Store

__all__ = ["run_task", "task_of", "metric_row", "execute", "execute_all", "Executed", "WINDOW_PER_THREAD"]

NO_ROOM_KEY = "_no_room"  # a row's key (never stored) when its run could not write for want of room
WINDOW_PER_THREAD = 4  # tasks in flight per worker thread: enough to keep workers busy between results


def _number(x: object) -> float | None:
    return float(x) if isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) else None


def metric_row(m: dict) -> dict:
    """The flat, scalar part of a run's metrics.json (see sweep_store.METRICS)."""
    row: dict[str, object] = {"status": m["status"], "reason": m["reason"], "t_end": m["t_end"],
                              "wall_s": m["timing"]["wall_s"]}
    for ax in JOINTS:
        a = m["axes"][ax]
        for name in METRICS:
            if name == "last_period_rms_e_deg":
                v = a["last_period"]["rms_e_deg"]
            elif name.startswith("disturbance_"):  # the block is there only with torque events
                v = a.get("disturbance", {}).get(name.removeprefix("disturbance_"))
            else:
                v = a.get(name)
            row[f"{ax}_{name}"] = _number(v)
    return row


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _record(vr, path: Path, point: dict) -> None:  # noqa: ANN001 - runner.VariantRun
    """Write one run's Rerun recording (as `pantilt-mj run` writes it; ``scenario_text`` is the base
    file's, ``sweep_point`` the point's axis and drawn plant values as JSON)."""
    import json

    import numpy as np

    from ..sim.events import event_spans
    from ..output.recording import Recorder

    sc, loop = vr.scenario, vr.loop
    meta = {"scenario": sc.name, "scenario_file": str(sc.path), "scenario_text": sc.text,
            "variant": vr.variant, "seed": vr.seed, "sweep_point": json.dumps(point)}
    path.parent.mkdir(parents=True, exist_ok=True)
    rec = Recorder(path, loop.model, roots=["run"], meta=meta, force=True,
                   true_params={"J": np.asarray(loop.true_params.J), "Fs": np.asarray(loop.true_params.Fs)})
    try:
        rec.log_chunk("run", vr.record, 0, vr.record.size)
        rec.log_events("run", event_spans(sc))
        rec.finish(vr.metrics)
    finally:
        rec.close()


def run_task(task: dict) -> dict:
    """Run one (point, variant, seed) in this process: its row (status "failed" when the run is refused,
    a UserError); any other exception propagates (a bug).

    ``task``: point, seed, variant, values (axis columns), plant (drawn values), scenario (the TOML
    table), base_path, base_text, record (a .rrd path or None).
    """
    from ..scenario.schema import scenario_from_dict

    t0 = time.perf_counter()
    row: dict[str, object] = {"point": task["point"], "seed": task["seed"], "variant": task["variant"],
                              **task["values"], **task["plant"]}
    try:
        sc = scenario_from_dict(task["scenario"], Path(task["base_path"]), task["base_text"])
        # a point without a recording runs in windows: no whole-run record, metrics in the stream
        vr = run_gated(sc, task["variant"], task["seed"], keep_record=bool(task["record"]))
        row.update(metric_row(vr.metrics))
        if task["record"]:
            _record(vr, Path(task["record"]), {"point": task["point"], **task["values"], **task["plant"]})
    except Exception as exc:
        if no_room(exc):  # a full disk is no result of the point's: not stored, the next --resume reruns it
            return row | {NO_ROOM_KEY: _one_line(exc)}
        if not isinstance(exc, UserError):
            raise
        row.update(status="failed", reason=_one_line(exc))  # the run refused (a value, a user's controller)
    row["point_wall_s"] = time.perf_counter() - t0
    return row


def _tasks(sweep: Sweep, store: Store) -> Iterator[dict]:
    """The tasks not yet in the store, lazily, in the sweep's order."""
    record = set(sweep.spec.record)
    for p in sweep.points:
        for v in sweep.variants:
            if (p.point, v, p.seed) in store.done:
                continue
            rrd = store.record_dir / f"p{p.point}_s{p.seed}_{v}.rrd" if p.point in record else None
            yield task_of(sweep, p, v, rrd)


def task_of(sweep: Sweep, p: Point, variant: str, record: Path | None = None) -> dict:
    """The task (:func:`run_task`'s argument) of ``variant`` at point ``p``; ``record``: its .rrd, or None."""
    return {"point": p.point, "seed": p.seed, "variant": variant, "values": p.values, "plant": p.plant,
            "scenario": sweep.scenario_table(p), "base_path": str(sweep.base_path), "base_text": sweep.base_text,
            "record": None if record is None else str(record.resolve())}


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def _handshake(address: str, timeout: float) -> None:
    """A one-line UserError unless a Dask scheduler at ``address`` answers Dask's handshake within ``timeout`` s.

    distributed's Client bounds its attempts to connect by its timeout, but then waits for the handshake's
    answer without one: a server that accepts the connection and does not speak Dask (an HTTP server on that
    port) would hold it for ever. Here the whole exchange has the deadline."""
    import asyncio

    from distributed.comm import connect
    from distributed.security import Security

    async def exchange() -> None:  # Dask retries a refused connection: its own limit is past the deadline here
        comm = await connect(address, timeout=2 * timeout, **Security().get_connection_args("client"))
        await comm.close()

    try:
        asyncio.run(asyncio.wait_for(exchange(), timeout))
    except TimeoutError:
        raise UserError(f"--scheduler: cannot connect to {address}: no Dask scheduler answered within {timeout:g} s "
                        "(--scheduler-timeout)") from None
    except Exception as exc:  # noqa: BLE001 - whatever the peer sent, it is not a Dask scheduler's answer
        raise UserError(f"--scheduler: cannot connect to {address}: {_one_line(exc)}") from None


class _Cluster:
    """A Dask client: on a new LocalCluster (``workers`` processes of ``threads`` threads each), or on the
    scheduler at ``address`` (which must answer within ``timeout`` s)."""

    def __init__(self, workers: int | None, address: str | None, dashboard: bool = False,
                 timeout: float = SCHEDULER_TIMEOUT_S, threads: int = 1) -> None:
        from distributed import Client, LocalCluster

        self.cluster = None
        if dashboard:
            try:
                import bokeh  # noqa: F401 - distributed serves its dashboard only with bokeh installed
            except ImportError:
                raise UserError("--dashboard: Dask's dashboard needs bokeh (pip install bokeh)") from None
        if address:
            if not address.startswith("inproc://"):  # a cluster in this process answers on its own event loop
                _handshake(address, timeout)
            try:
                self.client = Client(address, timeout=timeout)
            except (OSError, TimeoutError) as exc:
                raise UserError(f"--scheduler: cannot connect to {address}: {_one_line(exc)}") from None
        else:
            n = workers or os.cpu_count() or 1
            # worker processes inherit an ignored SIGINT: Ctrl-C in a terminal reaches the whole process
            # group, and only this process should handle it (closing the cluster), not print one
            # traceback per worker
            old = signal.signal(signal.SIGINT, signal.SIG_IGN) if _main_thread() else None
            try:
                with warnings.catch_warnings():  # the scheduler's HTTP endpoint on another loopback port:
                    warnings.filterwarnings("ignore", message="Port .* is already in use")  # harmless
                    self.cluster = LocalCluster(n_workers=n, threads_per_worker=threads, processes=True,
                                                host="127.0.0.1",
                                                dashboard_address="127.0.0.1:0" if dashboard else None,
                                                silence_logs=logging.ERROR)
            finally:
                if old is not None:
                    signal.signal(signal.SIGINT, old)
            self.client = Client(self.cluster)
            if dashboard:
                print(f"dashboard: {self.client.dashboard_link}", file=sys.stderr)

    def threads(self) -> int:
        return max(1, sum(self.client.nthreads().values()))

    def close(self) -> None:
        """Close the client and our LocalCluster, their shutdown log lines silenced (the workers', and the
        nannies' and scheduler's in this process); a running cluster at ``--scheduler`` is left alone."""
        if self.cluster is None:
            self.client.close(timeout=10)
            return
        loggers = [logging.getLogger(n) for n in ("distributed", "tornado")]
        levels = [lg.level for lg in loggers]
        try:
            self.client.run(_quiet_shutdown)
        except Exception:  # noqa: BLE001 - a worker already gone: nothing to silence there
            pass
        for lg in loggers:
            lg.setLevel(logging.CRITICAL)
        try:
            self.client.close(timeout=10)
            self.cluster.close(timeout=10)
        finally:
            for lg, lv in zip(loggers, levels):
                lg.setLevel(lv)


def _quiet_shutdown() -> None:
    """Run on each worker before the cluster closes: its Dask log lines from then on are dropped."""
    for name in ("distributed", "tornado"):
        logging.getLogger(name).setLevel(logging.CRITICAL)


def _progress(total: int, initial: int, enabled: bool):  # noqa: ANN202 - tqdm or None
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit="run", file=sys.stderr, dynamic_ncols=True, smoothing=0.05)


def _row_of(fut, task: dict) -> dict:  # noqa: ANN001 - distributed.Future
    """The future's row; a task that killed its workers (KilledWorker) is a failed row; the task's own
    exception (a bug in the row code) propagates with its traceback."""
    from distributed import KilledWorker

    try:
        return fut.result()
    except KilledWorker as exc:
        return {"point": task["point"], "seed": task["seed"], "variant": task["variant"], **task["values"],
                **task["plant"], "status": "failed", "reason": _one_line(exc)}


@dataclass
class Executed:
    """What :func:`execute` did: tasks run, wall time (s) to start the cluster and to the last result, threads."""

    runs: int = 0
    cluster_s: float = 0.0
    wall_s: float = 0.0
    threads: int = 0


def execute(sweep: Sweep, store: Store, workers: int | None = None, scheduler: str | None = None,
            progress: bool = True, dashboard: bool = False, scheduler_timeout: float = SCHEDULER_TIMEOUT_S,
            threads: int = 1) -> Executed:
    """Run every task missing from ``store``. KeyboardInterrupt propagates after the rows already
    received are flushed to the store. ``dashboard``: the LocalCluster's dashboard on a loopback port
    (off by default); ``scheduler_timeout``: how long (s) the ``scheduler`` may take to answer;
    ``threads``: runs at once in each LocalCluster worker process (:mod:`pantilt_mj.sweep.gate`)."""
    return execute_all([(sweep, store)], workers, scheduler, progress, dashboard, scheduler_timeout, threads)


def execute_all(jobs: list[tuple[Sweep, Store]], workers: int | None = None, scheduler: str | None = None,
                progress: bool = True, dashboard: bool = False,
                scheduler_timeout: float = SCHEDULER_TIMEOUT_S, threads: int = 1) -> Executed:
    """:func:`execute` for several sweeps on one cluster (the leaderboard's scenarios): every job's missing
    tasks in turn, each row into its own job's store."""
    from distributed import as_completed

    t0 = time.perf_counter()
    total = sum(len(sw.points) * len(sw.variants) for sw, _ in jobs)
    todo = ((st, task) for sw, st in jobs for task in _tasks(sw, st))
    first = next(todo, None)
    stats = Executed()
    if first is None:
        return stats
    bar = _progress(total, sum(len(st.done) for _, st in jobs), progress and sys.stderr.isatty())
    cl = _Cluster(workers, scheduler, dashboard, scheduler_timeout, threads)
    stats.cluster_s = time.perf_counter() - t0
    try:
        stats.threads = cl.threads()
        window = WINDOW_PER_THREAD * stats.threads
        pending: dict[str, tuple[Store, dict]] = {}

        def submit(job: tuple[Store, dict]):  # noqa: ANN202
            task = job[1]
            key = f"pantilt-{task['point']}-{task['variant']}-{task['seed']}-{os.urandom(4).hex()}"
            pending[key] = job
            return cl.client.submit(run_task, task, key=key, pure=False)

        ac = as_completed([submit(first)])
        for _ in range(window - 1):
            job = next(todo, None)
            if job is None:
                break
            ac.add(submit(job))
        for fut in ac:
            st, task = pending.pop(fut.key)
            row = _row_of(fut, task)
            if NO_ROOM_KEY in row:
                raise DiskFull(f"{st.root}: point {row['point']} [{row['variant']}] seed {row['seed']}: "
                               f"{row[NO_ROOM_KEY]}; the rows received are kept, --resume runs the others")
            st.add(row)
            stats.runs += 1
            stats.wall_s = time.perf_counter() - t0
            if bar is not None:
                bar.update(1)
            job = next(todo, None)
            if job is not None:
                ac.add(submit(job))
    finally:
        if bar is not None:
            bar.close()
        for _, st in jobs:
            st.flush()
        try:
            cl.close()
        except Exception:  # noqa: BLE001 - shutting down after Ctrl-C; the rows are stored
            pass
    return stats
