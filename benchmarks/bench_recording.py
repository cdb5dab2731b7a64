"""Time and size of writing a paper-sized recording (60 s at 1 kHz, 2 joints).

Run by hand: ``.venv/bin/python benchmarks/bench_recording.py [--seconds 60] [--out DIR]``.
Prints, per case, the wall time of the write (s) and the file size (MB), to compare
with a run's own wall time. The record is synthetic (eq 42 trajectory plus noise): the
recording's cost depends on the row count, not on the values.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from pantilt_mj.plant.model import load_model
from pantilt_mj.sim.record import FIELDS, Record
from pantilt_mj.output.recording import Recorder, write_recording
from pantilt_mj.trajectory import PaperTrajectory

TRUE = {"J": np.array([2.7, 1.5]), "Fs": np.array([3.1, 0.4])}


def synthetic_record(duration: float, rate: float = 1000.0, seed: int = 0) -> Record:
    """Every field filled: q_des from eq (42), the rest that plus noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(round(duration * rate))) / rate
    s = PaperTrajectory().sample(t)
    arrays = {"t": t}
    for name in FIELDS:
        base = {"q_des": s.q, "qd_des": s.qd, "qdd_des": s.qdd, "qd": s.qd, "qdd": s.qdd}.get(name, s.q)
        arrays[name] = base + 1e-3 * rng.standard_normal(base.shape)
    return Record.from_arrays(arrays)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="simulated duration (s), default 60")
    ap.add_argument("--out", type=Path, default=None, help="directory for the .rrd files (default: a temp dir)")
    args = ap.parse_args()
    model = load_model()
    record = synthetic_record(args.seconds)
    other = synthetic_record(args.seconds, seed=1)
    out = args.out or Path(tempfile.mkdtemp(prefix="bench_recording_"))
    out.mkdir(parents=True, exist_ok=True)
    meta = {"scenario": "bench", "variant": "synthetic", "seed": 0}

    def once(name: str, write) -> None:  # noqa: ANN001
        path = out / f"{name}.rrd"
        t0 = time.perf_counter()
        write(path)
        dt = time.perf_counter() - t0
        print(f"{name:<28} {dt:6.2f} s  {path.stat().st_size / 1e6:6.1f} MB  ({record.size} rows/root)")

    def live(path: Path) -> None:
        with Recorder(path, model, meta=meta, true_params=TRUE, force=True) as rec:
            for s in range(0, record.size, 100):  # the loop's pattern: every 0.1 s of sim time
                rec.log_chunk("run", record, s, min(record.size, s + 100))
            rec.finish({"bench": True})

    print(f"{args.seconds:g} s at 1 kHz, 2 joints, {len(FIELDS)} fields; files in {out}")
    once("whole record, one call", lambda p: write_recording(p, model, {"run": record}, meta=meta,
                                                             true_params=TRUE, force=True))
    once("live, 0.1 s pieces", live)
    once("compare, 2 roots", lambda p: write_recording(p, model, {"afb": record, "no_afb": other}, meta=meta,
                                                       true_params=TRUE, force=True))
    once("every panel at 1 kHz", lambda p: write_recording(p, model, {"run": record}, meta=meta,
                                                           true_params=TRUE, series_rate=None, force=True))


if __name__ == "__main__":
    main()
