"""The test suite as measured: the README's two test commands, each one's test count and wall time.

A *measured* experiment: its rows are timings of this machine at one moment, so ``verify`` never reruns
them (they cannot be equal to the bit); the README quotes them with their date, commit and load. The test
line's row is ``.ci/run`` on a fresh clone of the committed HEAD (a fresh virtual environment, the whole
suite, ``experiments render --check`` and ``experiments verify``, the wheel check); the fast subset's is
``pytest -q -m "not slow"`` in the checkout's environment, as a developer runs it after the quickstart.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from ..base import Experiment, Results, evaluator, job
from ..results import checkout_root

#: pytest's closing line: "N passed, M skipped, K deselected in T s" (any order, some absent)
_SUMMARY = re.compile(r"^=*\s*(?P<body>(\d+ \w+(, )?)+) in [\d.]+s", re.M)


def _counts(text: str) -> dict[str, int]:
    found = list(_SUMMARY.finditer(text))
    if not found:
        raise RuntimeError("no pytest summary line in the output")
    return {w: int(n) for n, w in re.findall(r"(\d+) (\w+)", found[-1]["body"])}


def _timed(cmd: list[str], cwd: Path, env: dict[str, str]) -> dict:
    load = os.getloadavg()[0]
    t0 = time.perf_counter()
    p = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    out = p.stdout + p.stderr
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited {p.returncode}: {out.strip().splitlines()[-1:]}")
    return {**_counts(out), "wall_s": round(wall, 1), "load_before": round(load, 2),
            "load_after": round(os.getloadavg()[0], 2), "cpus": os.cpu_count()}


@evaluator("suite.fast")
def _fast(_args: dict) -> dict:
    """``pytest -q -m "not slow"`` in the checkout."""
    return _timed([sys.executable, "-m", "pytest", "-q", "-m", "not slow", "-p", "no:cacheprovider"],
                  checkout_root(), dict(os.environ))


@evaluator("suite.ci")
def _ci(_args: dict) -> dict:
    """``bash .ci/run`` on a fresh clone of HEAD (CI's own conditions, a fresh virtual environment)."""
    root = checkout_root()
    with tempfile.TemporaryDirectory(prefix="pantilt-ci-") as tmp:
        clone = Path(tmp) / "clone"
        subprocess.run(["git", "clone", "-q", str(root), str(clone)], check=True)
        env = {k: v for k, v in os.environ.items() if not k.startswith(("VIRTUAL_ENV", "PYTHONPATH"))}
        return _timed(["bash", ".ci/run"], clone, {**env, "CI": "true"})


def _minutes(s: float) -> str:
    m, sec = divmod(round(s), 60)
    return f"{m} min {sec:02d} s" if m else f"{sec} s"


def _render(res: Results) -> dict[str, str]:
    if "suite" not in res.stored:  # a measurement, made after the commit it measures: none yet on a new checkout
        return {"suite": "Not measured yet on this commit's tests (`pantilt-mj experiments run suite`)."}
    meta = res.meta("suite")
    out = res.by_id("suite")
    when = f"{meta['created'][:10]}, commit {meta['commit'].removesuffix('+dirty')[:7]}"
    ci, fast = out["ci"], out["fast"]

    def tests(c: dict) -> str:
        return f"{c.get('passed', 0)} passed, {c.get('skipped', 0)} skipped" + (
            f" ({c['deselected']} deselected)" if c.get("deselected") else "")

    return {"suite": "\n".join([
        "| command | tests | wall time | load average (before, after) |", "|---|---|---|---|",
        f"| the test line (`.ci/run`, fresh clone and venv) | {tests(ci)} | {_minutes(ci['wall_s'])} | "
        f"{ci['load_before']:.1f}, {ci['load_after']:.1f} |",
        f"| the fast subset | {tests(fast)} | {_minutes(fast['wall_s'])} | "
        f"{fast['load_before']:.1f}, {fast['load_after']:.1f} |",
        "", f"Measured {when} on a shared {meta['cpus']}-core machine (`pantilt-mj experiments run suite`)."])}


EXPERIMENTS = [
    Experiment("suite", "the README's two test commands: tests and wall time (measured, never rerun by verify)",
               ("suite",), lambda: [job("ci", "suite.ci"), job("fast", "suite.fast")], _render, measured=True),
]
