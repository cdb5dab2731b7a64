"""Experiments shaped like ``pantilt-mj compare``: every variant of a shipped scenario, one ``run`` job each
(its whole metrics stored), and compare.json's summary rebuilt from the stored rows by the same functions
``compare`` calls (:func:`pantilt_mj.runner.compare_summary`, :func:`~pantilt_mj.runner.evaluate_checks`),
so a renderer prints what ``compare`` prints.
"""

from __future__ import annotations

from dataclasses import dataclass

from .base import Job, Results
from .jobs import run_job, scenario_table

__all__ = ["compare_jobs", "Compared", "compared"]


def compare_jobs(ref: str, prefix: str = "") -> list[Job]:
    """One full-metrics ``run`` job per variant of the shipped scenario ``ref``: id ``PREFIXNAME/VARIANT``."""
    _t, sc = scenario_table(ref)
    return [run_job(f"{prefix}{sc.name}/{v}", ref, v, full=True) for v in sc.variants]


@dataclass
class Compared:
    """A scenario's stored compare: the scenario, compare.json's summary (with its ``checks``) and each
    variant's metrics."""

    scenario: object
    summary: dict
    metrics: dict[str, dict]
    checks: list[tuple[str, bool, str]]


class _Run:
    """What compare_summary reads of a run: its metrics (``timing`` is not stored: empty)."""

    def __init__(self, metrics: dict) -> None:
        self.metrics = {**metrics, "timing": {}}


def compared(results: Results, experiment: str, ref: str, prefix: str = "") -> Compared:
    """The compare of ``ref`` as ``experiment``'s stored rows (:func:`compare_jobs` with ``prefix``) give it."""
    from ..runner import compare_summary, evaluate_checks

    _t, sc = scenario_table(ref)
    out = results.by_id(experiment)
    metrics = {v: out[f"{prefix}{sc.name}/{v}"] for v in sc.variants}
    summary = compare_summary(sc, {v: _Run(m) for v, m in metrics.items()})
    summary.pop("timing", None)
    checks = evaluate_checks(sc, summary)
    summary["checks"] = [{"metric": m, "passed": ok, "detail": d} for m, ok, d in checks]
    return Compared(sc, summary, metrics, checks)
