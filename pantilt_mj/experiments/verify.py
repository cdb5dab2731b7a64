"""Verify stored results: a stratified sample of rows rerun, each equal to the stored one to the bit.

The sample: each experiment's rows are grouped into strata (:meth:`Experiment.stratum_of`: a scenario ×
variant, else a job kind) and each stratum's rows put in one fixed order (shuffled by the experiment's name).
Verification takes rounds: in round ``r`` every stratum offers its row number ``seed + r`` (modulo its size),
the experiments' strata interleaved (each experiment's first stratum, then each one's second…, each one's
starting at ``seed``), so every scenario × variant of an experiment comes before any second row of one, and a
tight budget is shared among the experiments rather than spent on the first. Rows start in that order until
the time budget (less :data:`TAIL_S`) is spent; the ones under way then finish. ``seed`` defaults to the
commit's number (``git rev-list --count HEAD``): each commit checks the next rows of every stratum, and
successive commits together cover them all.

A result whose definition or inputs changed is *stale* (:func:`pantilt_mj.experiments.results.stale_reasons`);
verify names it with the command that regenerates it, and reruns none of its rows (they are not what the
definition runs any more).
"""

from __future__ import annotations

import random
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

from .base import Experiment, Row, canonical
from .execute import execute
from .results import load, stale_reasons

__all__ = ["plan", "verify", "Verdict", "commit_seed", "TAIL_S"]

#: seconds before the budget's end from which no row starts (the rows under way then finish)
TAIL_S = 10.0


def commit_seed(root: Path) -> int:
    """The number of commits up to HEAD (0 outside git)."""
    try:
        p = subprocess.run(["git", "rev-list", "--count", "HEAD"], cwd=root, capture_output=True, text=True,
                           timeout=30)
        return int(p.stdout.strip()) if p.returncode == 0 else 0
    except (OSError, subprocess.SubprocessError, ValueError):
        return 0


def _strata(exp: Experiment, rows: list[Row]) -> list[list[Row]]:
    groups: dict[str, list[Row]] = {}
    for r in rows:
        groups.setdefault(exp.stratum_of(r), []).append(r)
    rng = random.Random(exp.name)
    out = []
    for key in groups:
        g = list(groups[key])
        rng.shuffle(g)
        out.append(g)
    return out


def plan(stored: dict[str, tuple[Experiment, list[Row]]], seed: int, match: str | None = None) -> list[tuple[str, Row]]:
    """Every stored row in the order verify reruns them (module docstring): (experiment name, stored row)."""
    strata = {}
    for name, (exp, rows) in stored.items():
        rows = [r for r in rows if match is None or match in r["id"]]
        s = _strata(exp, rows)
        if s:
            k = seed % len(s)
            strata[name] = s[k:] + s[:k]
    taken: list[tuple[str, Row]] = []
    depth = max((len(g) for s in strata.values() for g in s), default=0)
    width = max((len(s) for s in strata.values()), default=0)
    for r in range(depth):  # round r: each stratum's r-th row, the experiments' strata interleaved
        for i in range(width):
            for name, s in strata.items():
                if i < len(s) and r < len(s[i]):
                    g = s[i]
                    taken.append((name, g[(seed + r) % len(g)]))
    return taken


@dataclass
class Verdict:
    """What verify found: per experiment, rows checked of rows stored; mismatches (id, the first key whose
    value differs, stored, rerun); stale results with their reasons; missing results."""

    checked: dict[str, tuple[int, int]] = field(default_factory=dict)
    mismatches: dict[str, list[tuple[str, str, object, object]]] = field(default_factory=dict)
    stale: dict[str, list[str]] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not self.mismatches and not self.stale


def _first_difference(a: object, b: object, where: str = "") -> tuple[str, object, object]:
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(a.keys() | b.keys()):
            if canonical(a.get(k)) != canonical(b.get(k)):
                return _first_difference(a.get(k), b.get(k), f"{where}.{k}" if where else k)
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        for i, (x, y) in enumerate(zip(a, b)):
            if canonical(x) != canonical(y):
                return _first_difference(x, y, f"{where}.{i}")
    return where or "out", a, b


def verify(catalog: dict[str, Experiment], names: list[str], root: Path, budget_s: float, workers: int,
           scheduler: str | None = None, seed: int | None = None, match: str | None = None,
           progress: bool = False) -> Verdict:
    """Check the stored results of ``names`` (module docstring)."""
    import json
    import time

    t0 = time.perf_counter()
    v = Verdict()
    current: dict[str, tuple[Experiment, list[Row]]] = {}
    for n in names:
        exp = catalog[n]
        if exp.measured:
            continue
        stored = load(n, root)
        why = stale_reasons(exp, stored, root)
        if why:
            v.stale[n] = why
            continue
        current[n] = (exp, stored["rows"])
    seed = commit_seed(root) if seed is None else seed
    order = plan(current, seed, match)
    jobs = [{k: r[k] for k in ("id", "kind", "args")} for _, r in order]
    rerun = execute(jobs, workers=workers, scheduler=scheduler, progress=progress, label="verify",
                    deadline=t0 + max(0.0, budget_s - TAIL_S))
    chosen = order[:len(rerun)]
    for n, (_exp, rows) in current.items():
        v.checked[n] = (sum(1 for m, _ in chosen if m == n), len(rows))
    for (n, old), new in zip(chosen, rerun):
        fresh = json.loads(json.dumps(new["out"], allow_nan=True))
        if canonical(fresh) != canonical(old["out"]):
            v.mismatches.setdefault(n, []).append((old["id"], *_first_difference(old["out"], fresh)))
    return v
