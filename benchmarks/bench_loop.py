"""Closed-loop throughput against its ceiling (run by hand: python benchmarks/bench_loop.py).

Throughput is simulated seconds per wall second. The ceiling is the same
model and timestep with a trivial Python PD callback in ``mjcb_control`` (one
numpy expression per physics step), i.e. what any Python controller costs at
least. Prints both and their ratio (goal: ≥ 0.5). Medians over repeats.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import mujoco

from pantilt_mj.loop import installed_control
from pantilt_mj.runner import build_loop
from pantilt_mj.scenario import load_scenario

ROOT = Path(__file__).resolve().parent.parent


def closed_loop(sc, variant: str, seconds: float) -> float:
    loop = build_loop(sc, variant, duration=seconds)
    t0 = time.perf_counter()
    loop.run()
    return seconds / (time.perf_counter() - t0)


def ceiling(model: mujoco.MjModel, seconds: float) -> float:
    d = mujoco.MjData(model)
    kp, kd = 50.0, 5.0

    def pd(m: mujoco.MjModel, d: mujoco.MjData) -> None:
        d.ctrl[:] = -kp * d.qpos - kd * d.qvel

    steps = int(round(seconds / model.opt.timestep))
    t0 = time.perf_counter()
    with installed_control(pd):
        mujoco.mj_step(model, d, steps)
    return seconds / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=str(ROOT / "scenarios" / "paper.toml"))
    ap.add_argument("--seconds", type=float, default=20.0, help="simulated seconds per repeat")
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    sc = load_scenario(args.scenario)
    build_loop(sc, next(iter(sc.variants)), duration=0.1).run()  # JIT warm-up
    model = build_loop(sc, next(iter(sc.variants)), duration=0.1).model
    ceil = [ceiling(model, args.seconds) for _ in range(args.repeats)]
    print(f"ceiling (Python PD callback): median {statistics.median(ceil):7.1f} sim s / wall s")
    for v in sc.variants:
        runs = [closed_loop(sc, v, args.seconds) for _ in range(args.repeats)]
        ratio = [a / b for a, b in zip(runs, ceil)]
        print(f"closed loop [{v:>12}]:       median {statistics.median(runs):7.1f} sim s / wall s"
              f"   ratio to ceiling {statistics.median(ratio):.2f} (min {min(ratio):.2f}, max {max(ratio):.2f})")


if __name__ == "__main__":
    main()
