"""What an experiment is: named jobs (data), an evaluator per job kind, and a renderer over stored rows.

A *job* is JSON data: ``{"id": str, "kind": str, "args": {...}}``. Its ``kind`` names an evaluator
(:func:`evaluator` registers one) that turns ``args`` into the job's ``out``, a JSON object, as a pure
function: the same args give the same out, to the bit (the house rule for runs). A *row* is a job with its
``out`` and its cost (``cost_s``, the wall seconds it took; never compared). An :class:`Experiment` is

- ``jobs()``: every job it runs (what it runs: scenarios, variants, seeds, overrides, sweeps, tunes);
- ``render(results)``: the text of each of its ``markers`` (``<!-- build:NAME -->`` blocks of README.md,
  docs/ and models/README.md) from stored rows (:class:`Results`), in seconds;
- ``figures(results)``: optional pictures (a path under the checkout → PNG bytes), also from stored rows;
- ``produce(execute)``: optional, for an experiment whose later jobs depend on earlier outs (a tune, then
  runs at its best parameters): it calls ``execute(jobs)`` as often as it needs and returns every row.

The digest of its definition (:meth:`Experiment.definition`) and of the files it reads
(:meth:`Experiment.inputs`) is stored with its rows, so a result whose definition or inputs changed is
*stale* (:mod:`pantilt_mj.experiments.verify` names it, with the command that regenerates it).
"""

from __future__ import annotations

import hashlib
import json
from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import UserError

__all__ = ["Job", "Row", "Experiment", "Results", "evaluator", "EVALUATORS", "digest", "job", "ids",
           "ExperimentError"]

Job = dict  # {"id": str, "kind": str, "args": dict}
Row = dict  # a job with "out" (dict) and "cost_s" (float)

#: job kind → its evaluator (args → out)
EVALUATORS: dict[str, Callable[[dict], dict]] = {}


class ExperimentError(UserError):
    """An experiment that cannot be run, rendered or verified as asked (a missing result, a bad name)."""


def evaluator(kind: str) -> Callable[[Callable[[dict], dict]], Callable[[dict], dict]]:
    """Register ``fn(args) -> out`` as the evaluator of job kind ``kind``."""
    def register(fn: Callable[[dict], dict]) -> Callable[[dict], dict]:
        if kind in EVALUATORS and EVALUATORS[kind] is not fn:
            raise ValueError(f"job kind {kind!r} registered twice")
        EVALUATORS[kind] = fn
        return fn
    return register


def job(id: str, kind: str, **args: object) -> Job:
    """One job (``args`` JSON-able)."""
    return {"id": id, "kind": kind, "args": args}


def canonical(obj: object) -> str:
    """JSON with sorted keys and no spaces: what a digest hashes."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=True)


def digest(obj: object) -> str:
    return hashlib.sha256(canonical(obj).encode()).hexdigest()


@dataclass(frozen=True)
class Experiment:
    """One named experiment (module docstring). ``stratum(job)``: the group verify samples across before a
    second row of any group (default: the job's scenario and variant, else its kind); ``version``: raise it
    when what a job's evaluator puts in ``out`` changes (the digest then names the result stale); ``measured``: its
    rows are measurements of the machine (wall times), quoted with their date and commit, never rerun by verify."""

    name: str
    what: str
    markers: tuple[str, ...]
    jobs: Callable[[], list[Job]]
    render: Callable[["Results"], dict[str, str]]
    inputs: Callable[[], list[Path]] = lambda: []
    figures: Callable[["Results"], dict[str, bytes]] | None = None
    produce: Callable[[Callable[[list[Job]], list[Row]]], list[Row]] | None = None
    version: int = 1
    stratum: Callable[[Job], str] | None = None
    measured: bool = False  # rows are measurements (timings): verify never reruns them, run --all skips them

    def definition(self) -> dict:
        """What it runs, as data: the digest of this names a changed definition."""
        return {"name": self.name, "version": self.version, "jobs": self.jobs()}

    def stratum_of(self, j: Job) -> str:
        if self.stratum is not None:
            return self.stratum(j)
        a = j["args"]
        if "variant" in a:
            return f"{a.get('scenario') or a.get('sweep') or ''}:{a['variant']}"
        return j["kind"]


@dataclass
class Results:
    """Stored rows of every experiment a renderer may read: ``rows(name)`` (a list), ``by_id(name)`` (id →
    out) and ``meta(name)`` (the stored file's other fields: commit, date, wall time)."""

    stored: dict[str, dict] = field(default_factory=dict)
    _by_id: dict[str, dict[str, dict]] = field(default_factory=dict, init=False, repr=False)

    def _get(self, name: str) -> dict:
        try:
            return self.stored[name]
        except KeyError:
            raise ExperimentError(f"no stored result for {name!r} (pantilt-mj experiments run {name})") from None

    def rows(self, name: str) -> list[Row]:
        return self._get(name)["rows"]

    def by_id(self, name: str) -> dict[str, dict]:
        if name not in self._by_id:  # renderers look rows up one by one: index each result once
            self._by_id[name] = {r["id"]: r["out"] for r in self.rows(name)}
        return self._by_id[name]

    def out(self, name: str, id: str) -> dict:
        try:
            return self.by_id(name)[id]
        except KeyError:
            raise ExperimentError(f"{name}: no stored row {id!r} (pantilt-mj experiments run {name})") from None

    def meta(self, name: str) -> dict:
        return {k: v for k, v in self._get(name).items() if k != "rows"}


def ids(jobs: Iterable[Job]) -> list[str]:
    """The jobs' ids, in order; a ValueError when one repeats (a renderer and verify find a row by its id)."""
    out = [j["id"] for j in jobs]
    dup = sorted(i for i, n in Counter(out).items() if n > 1)
    if dup:
        raise ValueError(f"job ids repeat: {dup[:5]}")
    return out
