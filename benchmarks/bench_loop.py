"""Closed-loop throughput against bare MuJoCo stepping (run by hand: python benchmarks/bench_loop.py).

Throughput is simulated seconds per wall second, on one model (the scenario's)
and timestep, recording off (no Rerun streaming; the run's record array is
always written). Rows, each as a median over repeats and as a ratio to the
first:

* ``mj_step, no callback``: MuJoCo alone, the ceiling;
* ``mj_step, Python PD callback``: a trivial Python ``mjcb_control`` (one
  numpy expression per physics step), what any Python callback costs at least;
* ``python engine [variant]`` and ``compiled engine [variant]``: the whole
  closed loop (``ClosedLoop.run``) for every variant of the scenario.

Goal (docs/engine.md): compiled engine ≥ 0.8× no-callback stepping. The
methods are interleaved within each repeat so that load from other processes
hits them alike; ratios are per repeat, then the median. Besides wall time,
the CPU time of this thread is shown (``time.thread_time``): on a shared
machine it leaves out the time spent waiting for a core.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable
from pathlib import Path

import mujoco

from pantilt_mj.sim.loop import installed_control
from pantilt_mj.runner import build_loop
from pantilt_mj.scenario.schema import Scenario, load_scenario

ROOT = Path(__file__).resolve().parent.parent


class Clock:
    """Wall and CPU seconds (this thread) of a block."""

    def __enter__(self) -> "Clock":
        self.wall, self.cpu = time.perf_counter(), time.thread_time()
        return self

    def __exit__(self, *exc: object) -> None:
        self.wall, self.cpu = time.perf_counter() - self.wall, time.thread_time() - self.cpu


def stepping(model: mujoco.MjModel, seconds: float, callback: Callable | None) -> Clock:
    """``mj_step`` over ``seconds`` with ``callback`` as mjcb_control (None: none)."""
    d = mujoco.MjData(model)
    steps = int(round(seconds / model.opt.timestep))
    with installed_control(callback), Clock() as c:
        mujoco.mj_step(model, d, steps)
    return c


def python_pd(m: mujoco.MjModel, d: mujoco.MjData) -> None:
    d.ctrl[:] = -50.0 * d.qpos - 5.0 * d.qvel


def closed_loop(sc: Scenario, variant: str, engine: str, seconds: float) -> Clock:
    sc.simulation.engine = engine
    loop = build_loop(sc, variant, duration=seconds)
    with Clock() as c:
        loop.run()
    return c


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=str(ROOT / "scenarios" / "paper.toml"))
    ap.add_argument("--seconds", type=float, default=20.0, help="simulated seconds per measurement")
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    sc = load_scenario(args.scenario)
    model = build_loop(sc, next(iter(sc.variants)), duration=0.1).model
    methods: dict[str, Callable[[], Clock]] = {
        "mj_step, no callback": lambda: stepping(model, args.seconds, None),
        "mj_step, Python PD callback": lambda: stepping(model, args.seconds, python_pd),
    }
    for engine in ("python", "compiled"):
        for v in sc.variants:
            methods[f"{engine} engine [{v}]"] = lambda e=engine, v=v: closed_loop(sc, v, e, args.seconds)
    for e in ("python", "compiled"):  # warm-up: JIT caches loaded, first-call costs out of the figures
        closed_loop(sc, next(iter(sc.variants)), e, 0.1)
    runs: dict[str, list[Clock]] = {k: [] for k in methods}
    for _ in range(args.repeats):
        for name, f in methods.items():
            runs[name].append(f())
    base = runs["mj_step, no callback"]
    print(f"{sc.name}: {args.seconds:g} sim s per measurement, {args.repeats} repeats, timestep "
          f"{model.opt.timestep * 1e3:g} ms, recording off; medians (min-max of the ratios)")
    print(f"{'':30s} {'sim s/wall s':>12s}  {'ratio to no callback':>20s}   {'sim s/CPU s':>11s}  ratio (CPU)")
    for name, r in runs.items():
        wall = [b.wall / a.wall for a, b in zip(r, base)]
        cpu = [b.cpu / a.cpu for a, b in zip(r, base)]
        print(f"{name:30s} {statistics.median(args.seconds / c.wall for c in r):12.1f}  "
              f"{statistics.median(wall):9.2f} ({min(wall):.2f}-{max(wall):.2f})   "
              f"{statistics.median(args.seconds / c.cpu for c in r):11.1f}  "
              f"{statistics.median(cpu):.2f} ({min(cpu):.2f}-{max(cpu):.2f})")


if __name__ == "__main__":
    main()
