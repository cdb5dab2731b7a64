"""Compiled-engine runs on native threads in one process (run by hand: python benchmarks/bench_threads.py).

``mujoco.mj_step`` releases the GIL and the compiled tick needs none, so
``ClosedLoop.run`` of several loops (each its own ``MjData``; the one
process-global callback reads each data's own state block) runs in parallel
on threads. Prints the wall time of the same batch of runs on 1 thread and on
``--threads`` threads, and the speedup; medians over repeats.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from pantilt_mj.runner import build_loop
from pantilt_mj.scenario.schema import load_scenario

ROOT = Path(__file__).resolve().parent.parent


def batch(sc, variants: list[str], seconds: float, threads: int) -> float:  # noqa: ANN001
    """Wall seconds to run every variant in ``variants`` on ``threads`` threads."""
    loops = [build_loop(sc, v, duration=seconds) for v in variants]
    t0 = time.perf_counter()
    with ThreadPoolExecutor(threads) as pool:
        results = list(pool.map(lambda lp: lp.run(), loops))
    wall = time.perf_counter() - t0
    assert all(r.status == "completed" for r in results)
    return wall


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=str(ROOT / "scenarios" / "paper.toml"))
    ap.add_argument("--seconds", type=float, default=10.0, help="simulated seconds per run")
    ap.add_argument("--runs", type=int, default=4, help="runs per batch (the scenario's variants in turn)")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    sc = load_scenario(args.scenario)
    sc.simulation.engine = "compiled"
    names = list(sc.variants)
    variants = [names[i % len(names)] for i in range(args.runs)]
    batch(sc, variants[:1], 0.1, 1)  # warm-up
    one, many = [], []
    for _ in range(args.repeats):
        one.append(batch(sc, variants, args.seconds, 1))
        many.append(batch(sc, variants, args.seconds, args.threads))
    total = args.runs * args.seconds
    speedup = [a / b for a, b in zip(one, many)]
    print(f"{args.runs} runs x {args.seconds:g} sim s, compiled engine, {os.cpu_count()} CPUs seen; medians")
    print(f"1 thread : {statistics.median(one):6.2f} s wall  ({total / statistics.median(one):6.1f} sim s / wall s)")
    print(f"{args.threads} threads: {statistics.median(many):6.2f} s wall  "
          f"({total / statistics.median(many):6.1f} sim s / wall s)")
    print(f"speedup {statistics.median(speedup):.2f} (min {min(speedup):.2f}, max {max(speedup):.2f})")


if __name__ == "__main__":
    main()
