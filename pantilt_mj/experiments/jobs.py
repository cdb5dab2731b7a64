"""The built-in job kinds: ``run`` (one variant of a shipped scenario, with overrides) and ``sweep`` (one
task of a shipped sweep file, exactly as ``pantilt-mj sweep`` runs it).

Scenario and sweep references in a job are paths relative to the shipped library (``scenarios/``,
``sweeps/``): ``"paper.toml"``, ``"when/nominal.toml"``, ``"contest.toml"``; the result files name them
so (``scenarios/when/nominal.toml``) beside their digests.

``run`` args (all but ``scenario`` and ``variant`` optional):

- ``scenario``, ``variant``; ``seed`` (default the scenario's), ``duration`` (s, default the scenario's);
- ``overrides``: dotted scenario key → value, applied to the merged table in order (as a sweep's axes are:
  ``"observer.eps2"``, ``"plant.J"``, ``"variants.x"`` for a whole new variant, ``"events"`` for the list);
- ``perturbation``: a fraction: the plant drawn within ± it from the seed, as a sweep's
  ``plant_perturbation`` draws it (common random numbers);
- ``true_state``: the loop's test-only switch (the controller reads MuJoCo's exact q, q̇, q̈);
- ``full``: out is the run's whole metrics.json less ``timing``, ``version`` and ``signals`` (what
  ``compare`` and its reports read); else the flat row a sweep stores (:func:`pantilt_mj.sweep.engine.metric_row`
  less ``wall_s``) plus ``extra`` (dotted paths into metrics.json, each a key of out).
"""

from __future__ import annotations

import copy
from functools import lru_cache
from pathlib import Path

from ..library import scenario_dir, sweep_dir
from .base import Job, evaluator, job

__all__ = ["run_job", "sweep_jobs", "shipped_sweep", "task_row", "scenario_file", "sweep_file", "scenario_table",
           "job_inputs", "UNSTORED"]

#: metrics that are not results of the run (how long it took, which build ran it): never stored or compared
UNSTORED = ("timing", "version", "signals")


def scenario_file(ref: str) -> Path:
    """The shipped scenario file ``ref`` names (relative to the library)."""
    return scenario_dir() / ref


def sweep_file(ref: str) -> Path:
    return sweep_dir() / ref


def scenario_table(ref: str, overrides: dict | None = None):  # noqa: ANN201 - scenario.extends.Table
    """The merged table of ``ref`` with ``overrides`` applied (a copy), and the validated scenario."""
    from ..scenario.extends import read_table
    from ..scenario.schema import scenario_from_dict
    from ..sweep.spec import _set

    path = scenario_file(ref)
    t = read_table(path)
    raw = copy.deepcopy(t.raw)
    for k, v in (overrides or {}).items():
        _set(raw, k, copy.deepcopy(v))
    return t, scenario_from_dict(raw, path, t.text, t.origins)


def run_job(id: str, scenario: str, variant: str, **args: object) -> Job:
    """A ``run`` job (module docstring for ``args``)."""
    return job(id, "run", scenario=scenario, variant=variant, **args)


@evaluator("run")
def _run(a: dict) -> dict:
    from ..runner import _lookup, build_loop, run_variant
    from ..sweep.engine import metric_row
    from ..sweep.spec import perturbed_plant

    overrides = dict(a.get("overrides") or {})
    _t, sc = scenario_table(a["scenario"], overrides)
    seed = a.get("seed")
    frac = float(a.get("perturbation") or 0.0)
    if frac:
        drawn = perturbed_plant(sc, sc.simulation.seed if seed is None else seed, frac)
        overrides.update({f"plant.{k}": v for k, v in drawn.items()})
        _t, sc = scenario_table(a["scenario"], overrides)
    loop = None
    if a.get("true_state"):
        loop = build_loop(sc, a["variant"], seed, a.get("duration"), keep_record=False)
        loop.true_state = True  # the loop's test-only switch: the controller reads MuJoCo's state
    vr = run_variant(sc, a["variant"], seed=seed, duration=a.get("duration"), keep_record=False, loop=loop)
    m = vr.metrics
    if a.get("full"):
        return {k: v for k, v in m.items() if k not in UNSTORED}
    out = metric_row(m)
    out.pop("wall_s", None)
    for path in a.get("extra") or ():
        out[path] = _lookup(m, path)
    return out


@lru_cache(maxsize=8)
def _sweep_of_text(ref: str, text: str):  # noqa: ANN202 - sweep.spec.Sweep; keyed by the text: an edit reloads
    from ..sweep.spec import load_sweep

    return load_sweep(sweep_file(ref), yes=True)


def shipped_sweep(ref: str):  # noqa: ANN202 - sweep.spec.Sweep
    """The shipped sweep ``ref``, loaded and validated once per process and file content."""
    return _sweep_of_text(ref, sweep_file(ref).read_text(encoding="utf-8"))


def sweep_jobs(ref: str, prefix: str = "") -> list[Job]:
    """Every task of the shipped sweep ``ref`` as a ``sweep`` job, in the sweep's order: id
    ``PREFIXp{point}/{variant}/s{seed}``."""
    sw = shipped_sweep(ref)
    return [job(f"{prefix}p{p.point}/{v}/s{p.seed}", "sweep", sweep=ref, point=p.point, variant=v, seed=p.seed)
            for p in sw.points for v in sw.variants]


def task_row(sw, point: int, variant: str, seed: int) -> dict:  # noqa: ANN001 - sweep.spec.Sweep
    """The row the sweep engine stores for ``sw``'s (point, variant, seed), less its wall times."""
    from ..sweep.engine import run_task, task_of

    p = next((p for p in sw.points if p.point == point and p.seed == seed), None)
    if p is None:
        raise KeyError(f"{sw.path.name}: no point {point} at seed {seed}")
    row = run_task(task_of(sw, p, variant))
    for k in ("wall_s", "point_wall_s"):
        row.pop(k, None)
    return row


@evaluator("sweep")
def _sweep_task(a: dict) -> dict:
    """The row ``pantilt-mj sweep`` stores for (point, variant, seed), less its wall times."""
    sw = shipped_sweep(a["sweep"])
    return task_row(sw, a["point"], a["variant"], a["seed"])


def job_inputs(jobs: list[Job]) -> list[Path]:
    """The scenario and sweep files ``jobs`` read (each extends chain and each sweep's base included)."""
    from ..scenario.extends import read_table

    files: dict[Path, None] = {}
    for ref in dict.fromkeys(j["args"]["scenario"] for j in jobs if "scenario" in j["args"]):
        files.update(dict.fromkeys(read_table(scenario_file(ref)).files))
    for ref in dict.fromkeys(j["args"]["sweep"] for j in jobs if "sweep" in j["args"]):
        sw = shipped_sweep(ref)
        files[sweep_file(ref)] = None
        files.update(dict.fromkeys(read_table(sw.base_path).files))
    return list(files)
