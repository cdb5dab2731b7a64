"""What a run writes besides its metrics, measured on real files: the record file's schema and size
(docs/recording.md, "The record file") and the Rerun recording's size against its estimate
(docs/long-runs.md, "What a long run costs").

Each job runs a variant of a shipped scenario as ``pantilt-mj run`` does (the same run metadata, the record
file in 2 s batches, the recording's chunks as the loop makes them), writes the file into a temporary folder
it deletes, and returns what the block shows. A file's size is not a pure function of the job's args, so the
sizes are stored at the precision the blocks print them (the rest is exact):

- ``record.arrow`` holds the scenario file's absolute path in its schema (twice): its size moves with the
  checkout's path by some bytes. Stored: bytes per tick (whole), the file in MB (one decimal) and the
  estimate ÷ file (three decimals); the ticks, columns, batches and every column's unit and meaning exact.
- ``run.rrd`` also holds the run's metrics (its wall times among them), a random recording id and rerun's
  own timestamps: two runs of the same job write files some bytes apart. Stored: the file in MB (two
  decimals) and the estimate ÷ file (two); the estimate itself (:func:`~pantilt_mj.output.recording.
  recording_bytes`, bytes) exact.

Job kinds: ``recording.record_file`` (args ``scenario``, ``variant``) and ``recording.rrd_size`` (args
``scenario``, ``variant``, ``duration`` s, ``rate_hz``: the scenario's ``recording.rate_hz`` or None).
"""

from __future__ import annotations

import tempfile
import textwrap
from pathlib import Path

from ...plant.model import JOINTS
from ...output.report import run_meta
from ..base import Experiment, Job, Results, evaluator, job
from ..jobs import job_inputs, scenario_table


def _signals(sc, variant: str) -> tuple:  # noqa: ANN001 - a Scenario
    from ...control.base import KINDS

    return KINDS[sc.controller_for(variant).kind].signals


# -- the record file ---------------------------------------------------------------------------------------
@evaluator("recording.record_file")
def _record_file(a: dict) -> dict:
    import pyarrow as pa
    import pyarrow.ipc as ipc

    from ...output.record_file import RECORD_FILE, RecordFile, file_bytes, metadata, read
    from ...runner import run_variant, window_ticks

    _t, sc = scenario_table(a["scenario"])
    variant = a["variant"]
    meta = {**run_meta(sc, variant), "dt": repr(1.0 / sc.simulation.control_rate)}
    with tempfile.TemporaryDirectory(prefix="pantilt-record-file-") as tmp:
        path = Path(tmp) / RECORD_FILE
        path.touch()  # RecordFile writes a staged file that exists
        with RecordFile(path, _signals(sc, variant), meta, batch_rows=window_ticks(sc)) as arrow:
            run_variant(sc, variant, keep_record=False, sinks=(arrow,))
        with pa.OSFile(str(path), "rb") as f:
            reader = ipc.open_file(f)
            schema, batches = reader.schema, reader.num_record_batches
        rec, size, stored = read(path), path.stat().st_size, metadata(path)
    estimate = file_bytes(rec.size, rec.signals, window_ticks(sc), stored)
    blocks = [("t", "t"), *((name.rsplit(".", 1)[0], name) for name in schema.names[1::len(JOINTS)])]
    return {"blocks": [[block, *(schema.field(name).metadata[k].decode() for k in (b"unit", b"meaning"))]
                       for block, name in blocks],
            "ticks": rec.size, "columns": len(schema), "batches": batches,
            "duration_s": float(rec.t[-1]) + float(stored["dt"]),
            "bytes_per_tick": round(size / rec.size), "file_mb": round(size / 1e6, 1),
            "estimate_over_file": round(estimate / size, 3)}


def _record_file_jobs() -> list[Job]:
    return [job("paper/afb", "recording.record_file", scenario="paper.toml", variant="afb")]


def _render_record_file(res: Results) -> dict[str, str]:
    """The paper run's record file: each column block with its unit and meaning; its ticks, columns,
    batches, bytes per tick, size (MB) and the estimate ÷ the file."""
    (row,) = res.rows("record-file")
    r, a = row["out"], row["args"]
    cols = ["| columns | unit | meaning |", "|---|---|---|"]
    for block, unit, meaning in r["blocks"]:
        names = "`t`" if block == "t" else ", ".join(f"`{block}.{j}`" for j in JOINTS)
        cols.append(f"| {names} | {unit} | {meaning.replace('|', chr(92) + '|')} |")
    size = ["| run | ticks | columns | batches | bytes per tick | file | estimate / file |",
            "|---|---|---|---|---|---|---|",
            f"| {Path(a['scenario']).stem} {a['variant']}, {r['duration_s']:.1f} s | {r['ticks']:,} | {r['columns']} | "
            f"{r['batches']} | {r['bytes_per_tick']:.0f} | {r['file_mb']:.1f} MB | {r['estimate_over_file']:.3f} |"]
    return {"record-file": "\n".join(cols), "record-file.size": "\n".join(size)}


# -- the Rerun recording -----------------------------------------------------------------------------------
@evaluator("recording.rrd_size")
def _rrd_size(a: dict) -> dict:
    import numpy as np

    from ...output.recording import Recorder, recording_bytes
    from ...output.recording.writer import DEFAULT_CHUNK_SECONDS
    from ...plant.model import load_model, read_params
    from ...runner import run_variant
    from ...sim.events import event_spans

    rate = a.get("rate_hz")
    _t, sc = scenario_table(a["scenario"], None if rate is None else {"recording.rate_hz": rate})
    variant, duration = a["variant"], float(a["duration"])
    model = load_model(sc.model_path(), sc.plant.overrides())
    true = read_params(model)
    with tempfile.TemporaryDirectory(prefix="pantilt-rrd-size-") as tmp:
        path = Path(tmp) / "run.rrd"
        rec = Recorder(path, model, roots=["run"], meta=run_meta(sc, variant),
                       true_params={"J": np.asarray(true.J), "Fs": np.asarray(true.Fs)}, duration=duration,
                       chunk_seconds=DEFAULT_CHUNK_SECONDS, rate_hz=sc.recording.rate_hz, force=True)
        try:
            vr = run_variant(sc, variant, duration=duration, keep_record=False,
                             on_chunk=lambda record, start, stop: rec.log_chunk("run", record, start, stop))
            rec.log_events("run", event_spans(vr.scenario))
            rec.finish(vr.metrics)
        finally:
            rec.close()
        written = path.stat().st_size
    estimate = recording_bytes(1, duration, sc.simulation.control_rate, sc.recording.rate_hz,
                               _signals(sc, variant))
    return {"estimate_bytes": estimate, "written_mb": round(written / 1e6, 2),
            "estimate_over_written": round(estimate / written, 2)}


#: the paper run (afb) recorded: (duration s, recording.rate_hz or None)
RRD_CASES = ((1.0, None), (15.0, None), (15.0, 20.0))


def _rrd_jobs() -> list[Job]:
    return [job(f"{d:g}s/" + (f"{rate:g}Hz" if rate else "default"), "recording.rrd_size", scenario="paper.toml", variant="afb",
                duration=d, rate_hz=rate) for d, rate in RRD_CASES]


def _render_rrd(res: Results) -> dict[str, str]:
    """Each recorded run: its rate cap, the estimate and the file written (MB), and their ratio."""
    out = ["| run | `recording.rate_hz` | estimate | written | estimate / written |", "|---|---|---|---|---|"]
    for j in _rrd_jobs():
        a, r = j["args"], res.out("recording-size", j["id"])
        out.append(f"| {Path(a['scenario']).stem} {a['variant']}, {a['duration']:g} s | {a['rate_hz'] or 'default'} | "
                   f"{r['estimate_bytes'] / 1e6:.2f} MB | {r['written_mb']:.2f} MB | {r['estimate_over_written']:.2f} |")
    meta = res.meta("recording-size")
    out += ["", *textwrap.wrap(f"Measured {meta['created'][:10]} on commit {meta['commit'][:12]} (`pantilt-mj "
                               "experiments run recording-size`): a run.rrd's size moves by some hundred bytes from "
                               "run to run, so these are measurements, which `experiments verify` does not rerun.",
                               110)]
    return {"recording-size": "\n".join(out)}


EXPERIMENTS = [
    Experiment("record-file", "the paper run's record file (pantilt-mj run paper --variant afb --record-file): its "
               "schema's columns, and its size against the estimate", ("record-file", "record-file.size"),
               _record_file_jobs, _render_record_file, inputs=lambda: job_inputs(_record_file_jobs())),
    Experiment("recording-size", "the paper run (afb) recorded for 1 s and 15 s, and 15 s at 20 Hz: each run.rrd "
               "against the estimate", ("recording-size",), _rrd_jobs, _render_rrd,
               inputs=lambda: job_inputs(_rrd_jobs()), stratum=lambda j: j["id"], measured=True),
]
