"""A user's compiled controller against the built-in kind it mirrors, whole process (run by hand).

    python benchmarks/bench_user_controller.py [--duration 60] [--repeats 5]

``examples/compiled_controller.py`` and ``.toml`` are copied to a temporary folder outside the repository
and ``pantilt-mj run`` is timed there as a user would run it, once per variant: ``pd`` (the built-in) and
``compiled`` (the user's PD, same gains, its step compiled), and for ``examples/custom_controller.toml``
the Python-object PD (``custom``) beside them. Each process is timed twice, for ``--duration`` and for
one control tick; the difference is the cost of the simulated seconds without the start-up (imports, the
numba cache loads, the model). CPU time of the child (user + system) is used besides wall time, so other
load on a shared machine counts less. The variants are interleaved within each repeat; the figure is the
median over repeats of speed(variant) / speed(pd) with speed = simulated s / (time(D) − time(one tick)).

Goal (issue 20): the compiled user controller at ≥ 0.8× the built-in's speed.
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CASES = {"pd": ("compiled_controller", "pd"), "compiled": ("compiled_controller", "compiled"),
         "custom (Python step)": ("custom_controller", "custom")}


def _timed(cwd: Path, scenario: str, variant: str, duration: float) -> tuple[float, float]:
    """(wall s, child CPU s) of one ``pantilt-mj run``."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "pantilt_mj.cli", "run", f"{scenario}.toml", "--variant", variant,
                    "--no-record", "--force", "--duration", str(duration), "--out", "out"], cwd=cwd, check=True,
                   stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=60.0, help="simulated seconds per run (default 60)")
    ap.add_argument("--repeats", type=int, default=5, help="repeats, interleaved (default 5)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        cwd = Path(tmp)
        for f in ("compiled_controller.py", "compiled_controller.toml", "custom_controller.py",
                  "custom_controller.toml"):
            shutil.copy(ROOT / "examples" / f, cwd)
        for name, (sc, v) in CASES.items():  # warm numba's caches beside the copies
            _timed(cwd, sc, v, 0.01)
        speed: dict[str, list[tuple[float, float]]] = {k: [] for k in CASES}
        for _ in range(args.repeats):
            for name, (sc, v) in CASES.items():
                w1, c1 = _timed(cwd, sc, v, args.duration)
                w0, c0 = _timed(cwd, sc, v, 0.001)
                speed[name].append((args.duration / (w1 - w0), args.duration / (c1 - c0)))
    print(f"{os.cpu_count()} cores, {args.duration:g} sim s per run, {args.repeats} repeats, start-up subtracted")
    print(f"{'variant':<22} {'sim s / wall s':>15} {'sim s / CPU s':>15} {'ratio (wall)':>13} {'ratio (CPU)':>12}")
    for name, runs in speed.items():
        rw = statistics.median(r[0] / b[0] for r, b in zip(runs, speed["pd"]))
        rc = statistics.median(r[1] / b[1] for r, b in zip(runs, speed["pd"]))
        print(f"{name:<22} {statistics.median(r[0] for r in runs):>15.1f} "
              f"{statistics.median(r[1] for r in runs):>15.1f} {rw:>13.2f} {rc:>12.2f}")


if __name__ == "__main__":
    main()
