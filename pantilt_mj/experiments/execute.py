"""Running jobs: in this process (one worker, no scheduler) or on a Dask cluster (the sweep engine's).

Every job's out is the same either way (jobs are pure functions of their args); ``cost_s`` is the wall time
each took, kept so that ``verify`` can fill its time budget, never compared.
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable, Iterator

from . import jobs as _builtin_kinds  # noqa: F401 - registers the built-in job kinds (run, sweep)
from .base import EVALUATORS, ExperimentError, Job, Row
from .catalog import catalog


__all__ = ["evaluate", "timed", "execute"]


def evaluate(j: Job) -> dict:
    """The out of one job: its kind's evaluator on its args (the catalog's modules register theirs on import,
    in a fresh worker process too)."""
    if j["kind"] not in EVALUATORS:
        catalog()
    try:
        fn = EVALUATORS[j["kind"]]
    except KeyError:
        raise ExperimentError(f"job {j['id']}: no evaluator of kind {j['kind']!r}") from None
    return fn(j["args"])


def timed(j: Job) -> Row:
    """One job run here: its row (``out`` and ``cost_s``)."""
    t0 = time.perf_counter()
    try:
        out = evaluate(j)
    except ExperimentError:
        raise
    except Exception as exc:  # noqa: BLE001 - named with its job, then re-raised as a bug or a user error
        exc.add_note(f"experiment job {j['id']} ({j['kind']}): {j['args']}")
        raise
    return {**j, "out": out, "cost_s": round(time.perf_counter() - t0, 3)}


def _bar(total: int, label: str, enabled: bool):  # noqa: ANN202 - tqdm or None
    if not enabled or total == 0:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="job", desc=label, file=sys.stderr, dynamic_ncols=True, smoothing=0.05)


def execute(jobs: list[Job], workers: int | None = 1, scheduler: str | None = None, progress: bool = False,
            label: str = "", deadline: float | None = None) -> list[Row]:
    """Every job's row, in the order of ``jobs``: here one after another (``workers`` 1, no ``scheduler``),
    else on a LocalCluster of ``workers`` processes (default one per core) or the cluster at ``scheduler``.
    ``deadline`` (a ``time.perf_counter()`` time): no job starts after it, the ones started finish, and the
    rows are those of the jobs that ran (a prefix of ``jobs``)."""
    bar = _bar(len(jobs), label, progress and sys.stderr.isatty())
    tick: Callable[[], None] = (lambda: bar.update(1)) if bar is not None else (lambda: None)
    todo = ((i, j) for i, j in enumerate(jobs) if deadline is None or time.perf_counter() < deadline)
    try:
        if not jobs:
            return []
        if scheduler is None and (workers or os.cpu_count() or 1) == 1:
            rows = []
            for _i, j in todo:
                rows.append(timed(j))
                tick()
            return rows
        return _on_cluster(todo, len(jobs), workers, scheduler, tick)
    finally:
        if bar is not None:
            bar.close()


def _on_cluster(todo: Iterator[tuple[int, Job]], n: int, workers: int | None, scheduler: str | None,
                tick: Callable[[], None]) -> list[Row]:
    from distributed import as_completed

    from ..sweep.engine import WINDOW_PER_THREAD, _Cluster

    cl = _Cluster(workers, scheduler)
    try:
        window = WINDOW_PER_THREAD * cl.threads()
        index: dict[str, int] = {}
        rows: list[Row | None] = [None] * n

        def submit(i: int, j: Job):  # noqa: ANN202 - a distributed.Future
            key = f"pantilt-exp-{i}-{os.urandom(4).hex()}"
            index[key] = i
            return cl.client.submit(timed, j, key=key, pure=False)

        ac = as_completed([submit(*first)] if (first := next(todo, None)) else [])
        for _ in range(window - 1):
            nxt = next(todo, None)
            if nxt is None:
                break
            ac.add(submit(*nxt))
        for fut in ac:
            rows[index.pop(fut.key)] = fut.result()
            tick()
            nxt = next(todo, None)
            if nxt is not None:
                ac.add(submit(*nxt))
        return [r for r in rows if r is not None]
    finally:
        cl.close()
