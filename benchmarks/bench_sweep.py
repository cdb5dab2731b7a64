"""Sweep throughput with 1 and 2 local workers, and the engine's and store's per-point overhead
(run by hand: python benchmarks/bench_sweep.py).

One sweep of ``--points`` seeds of the paper scenario's ``afb`` variant, each
run ``--duration`` simulated seconds, is run twice into fresh stores: on a
LocalCluster with 1 worker process and with 2. Throughput is runs per wall
second from the cluster being up to the last row stored (the cluster's start
is printed apart). Two overheads per run, both set against the wall time of
one paper-length run (62.8 s simulated, in this process):

- engine and store: (wall × workers − Σ worker task wall) / runs — the Dask
  round trip, the client's bookkeeping and the Parquet store (goal ≤ 5 %);
- runner outside the loop: Σ (worker task wall − loop wall) / runs — the
  scenario validation, the loop build (record allocation, trajectory
  samples) and the metrics, which `pantilt-mj run` pays as well.

Goal for throughput: 2 workers ≥ 1.8× 1 worker on 2 free cores.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from pantilt_mj.runner import run_variant
from pantilt_mj.scenario.schema import load_scenario
from pantilt_mj.sweep.engine import execute
from pantilt_mj.sweep.spec import load_sweep
from pantilt_mj.sweep.store import open_store, read_rows

ROOT = Path(__file__).resolve().parent.parent


def one(sweep_file: Path, out: Path, workers: int) -> tuple[float, float, float, float]:
    """(runs per wall s, cluster start s, engine+store and runner overhead per run s) on ``workers`` processes."""
    sweep = load_sweep(sweep_file)
    store = open_store(out, sweep, resume=False, force=False)
    ex = execute(sweep, store, workers=workers, progress=False)
    store.close()
    busy = ex.wall_s - ex.cluster_s
    rows = read_rows(out)
    sim, task = sum(rows.column("wall_s").to_pylist()), sum(rows.column("point_wall_s").to_pylist())
    return ex.runs / busy, ex.cluster_s, (busy * ex.threads - task) / ex.runs, (task - sim) / ex.runs


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=16, help="seeds, one run each")
    ap.add_argument("--duration", type=float, default=62.83185307179586, help="simulated s per run (default paper-length, 10 periods)")
    args = ap.parse_args()
    paper = ROOT / "scenarios" / "paper.toml"
    with tempfile.TemporaryDirectory() as tmp:
        sw = Path(tmp) / "bench.toml"
        sw.write_text(f'base = "{paper}"\nvariants = ["afb"]\nbaseline = "afb"\nseeds = {args.points}\n'
                      f'[[axes]]\nkey = "simulation.duration"\nvalues = [{args.duration!r}]\n')
        sc = load_scenario(paper)
        run_variant(sc, "afb", duration=0.1)  # JIT cache warm-up
        t0 = time.perf_counter()
        run_variant(sc, "afb")
        paper_wall = time.perf_counter() - t0
        print(f"paper-length run (62.8 sim s, afb, in process): {paper_wall:.2f} wall s")
        res = {n: one(sw, Path(tmp) / f"w{n}", n) for n in (1, 2)}
    for n, (thr, start, over, runner) in res.items():
        print(f"{n} worker{'s' * (n > 1)}: {thr:6.2f} runs / wall s ({args.points} runs of {args.duration:.2f} sim s; "
              f"cluster start {start:.1f} s); per run: engine+store {over * 1e3:6.1f} ms = "
              f"{100 * over / paper_wall:.1f} % of a paper-length run, runner outside the loop "
              f"{runner * 1e3:6.1f} ms")
    print(f"speed-up 2 / 1 workers: {res[2][0] / res[1][0]:.2f}x (goal >= 1.8 on 2 free cores)")


if __name__ == "__main__":
    main()
