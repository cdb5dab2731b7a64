"""Cost of one sensing tick: encoder_read + chgo_step for n = 2 joints.

Run by hand: ``python benchmarks/bench_sensing.py [--ticks N] [--repeats R]``.
Prints the median µs per tick (over R repeats of N ticks) for

1. the two kernels called from inside one njit loop (how the fused tick will
   call them; the goal is ≤ 3 µs per tick),
2. the two kernels called from Python (numba dispatch per call),
3. the Python wrappers ``Encoder.read`` + ``CascadedHGO.update``.
"""

from __future__ import annotations

import argparse
import platform
import time

import numba
import numpy as np
from numba import njit

from pantilt_mj.sensing.encoder import Encoder, EncoderConfig, encoder_read
from pantilt_mj.sensing.observer import CascadedHGO, ObserverConfig, chgo_step
from pantilt_mj.trajectory import PaperTrajectory


def _python_loop(q, params, noise, buf, head, y, Ad, Bd, x, out) -> float:
    """encoder_read + chgo_step for every row of q; the same loop compiled is _njit_loop."""
    acc = 0.0
    for k in range(q.shape[0]):
        encoder_read(q[k], params, noise[k], buf, head, y)
        chgo_step(Ad, Bd, x, y, out)
        acc += out[2, 0]
    return acc


_njit_loop = njit(_python_loop)


def _wrapper_loop(enc: Encoder, obs: CascadedHGO, q: np.ndarray, noise: np.ndarray) -> float:
    acc = 0.0
    for k in range(q.shape[0]):
        acc += obs.update(enc.read(q[k], noise[k]))[2, 0]
    return acc


def _cpu() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=20000, help="ticks per repeat")
    ap.add_argument("--repeats", type=int, default=31, help="repeats (median reported)")
    args = ap.parse_args()
    n, dt = 2, 1e-3
    q = np.ascontiguousarray(PaperTrajectory().sample(np.arange(args.ticks) * dt).q)
    enc = Encoder(EncoderConfig(noise_counts=1.0), n, seed=0)
    noise = enc.draw_noise(args.ticks)
    obs = CascadedHGO(ObserverConfig(), n, dt)
    y = np.zeros(n)

    def kernels_args():
        enc.reset(q[0])
        obs.reset(q[0])
        return q, enc.params, noise, enc.buf, enc.head, y, obs.Ad, obs.Bd, obs.x, obs.out

    _njit_loop(*kernels_args())  # compile
    _python_loop(*kernels_args())  # warm the dispatchers

    def median_us(fn) -> float:
        times = []
        for _ in range(args.repeats):
            a = kernels_args()
            t0 = time.perf_counter()
            fn(a)
            times.append((time.perf_counter() - t0) / args.ticks * 1e6)
        return float(np.median(times))

    njit_us = median_us(lambda a: _njit_loop(*a))
    py_us = median_us(lambda a: _python_loop(*a))
    wrap_us = median_us(lambda a: _wrapper_loop(enc, obs, q, noise))

    print(f"sensing tick benchmark: n = {n}, {args.ticks} ticks x {args.repeats} repeats, median")
    print(f"python {platform.python_version()}, numpy {np.__version__}, numba {numba.__version__}, {_cpu()}")
    rows = [
        ("encoder_read + chgo_step inside one njit loop", njit_us, "  (goal <= 3 us)"),
        ("encoder_read + chgo_step called from Python", py_us, ""),
        ("Encoder.read + CascadedHGO.update (wrappers)", wrap_us, ""),
    ]
    for label, us, note in rows:
        print(f"  {label:<46s}: {us:8.3f} us/tick{note}")


if __name__ == "__main__":
    main()
