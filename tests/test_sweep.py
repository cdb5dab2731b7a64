"""Sweeps: validation, a point equals `pantilt-mj run` to the bit, the store, and a real 2-worker LocalCluster
surviving a killed worker and Ctrl-C, then `--resume` completing with no duplicate and no missing row."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pantilt_mj.cli.app import main
from pantilt_mj.sweep.engine import _tasks, metric_row, run_task
from pantilt_mj.sweep.spec import load_sweep
from pantilt_mj.sweep.store import open_store, read_manifest, read_rows
from marks import slow_but_the_first

ROOT = Path(__file__).resolve().parent.parent
PAYLOAD = ROOT / "scenarios" / "payload_step.toml"


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def _sweep(tmp_path: Path, body: str, base: Path = PAYLOAD, name: str = "s.toml") -> Path:
    return _write(tmp_path / name, f'base = "{base}"\n{body}')


def _toml(d: dict, prefix: str = "") -> str:
    """A minimal TOML writer for scenario tables (scalars, lists, inline tables, arrays of tables)."""
    def val(x: object) -> str:
        if isinstance(x, bool):
            return "true" if x else "false"
        if isinstance(x, (int, float)):
            return repr(x)
        if isinstance(x, str):
            return json.dumps(x)
        if isinstance(x, list):
            return "[" + ", ".join(val(v) for v in x) + "]"
        return "{" + ", ".join(f"{k} = {val(v)}" for k, v in x.items()) + "}"

    flat = [f"{k} = {val(v)}" for k, v in d.items()
            if not isinstance(v, dict) and not (isinstance(v, list) and v and isinstance(v[0], dict))]
    out = "\n".join(flat) + "\n"
    for k, v in d.items():
        name = f"{prefix}{k}"
        if isinstance(v, dict):
            out += f"\n[{name}]\n" + _toml(v, f"{name}.")
        elif isinstance(v, list) and v and isinstance(v[0], dict):
            for item in v:
                out += f"\n[[{name}]]\n" + _toml(item, f"{name}.")
    return out


def test_point_equals_run_to_the_bit(tmp_path: Path) -> None:
    """A sweep point (swept event time and mass, encoder noise, perturbed plant, seed 3) against `pantilt-mj run`
    on the same scenario written out as a file, with --seed 3: every scalar of the row is equal."""
    sw = _sweep(tmp_path, """
variants = ["afb", "no_afb"]
baseline = "no_afb"
seeds = [3]
plant_perturbation = 0.1
record = [1]
[[axes]]
key = "simulation.duration"
values = [0.6]
[[axes]]
key = "events.0.at"
values = [0.3]
[[axes]]
key = "events.0.mass"
values = [0.25, 1.0]
[[axes]]
key = "encoder.noise_counts"
values = [1.0]
""")
    sweep = load_sweep(sw)
    store = open_store(tmp_path / "store", sweep, resume=False, force=False)
    task = [t for t in _tasks(sweep, store) if t["point"] == 1 and t["variant"] == "afb"][0]
    row = run_task(task)
    assert row["status"] == "completed" and row["events.0.mass"] == 1.0 and row["seed"] == 3
    assert row["plant.J.pan"] != pytest.approx(2.7, rel=1e-6)  # the plant was perturbed
    assert Path(task["record"]) == (tmp_path / "store" / "rrd" / "p1_s3_afb.rrd").resolve()
    assert Path(task["record"]).stat().st_size > 0  # the point the sweep file asks to record
    scen = _write(tmp_path / "point.toml", _toml(task["scenario"]))
    assert main(["run", str(scen), "--variant", "afb", "--seed", "3", "--no-record",
                 "--out", str(tmp_path / "run")]) == 0
    metrics = json.loads((tmp_path / "run" / "payload_step" / "afb" / "metrics.json").read_text())
    want = metric_row(metrics)
    del want["wall_s"]
    assert {k: row[k] for k in want} == want
    assert metrics["axes"]["pan"]["J_true"] == row["plant.J.pan"]


BAD = {
    "unknown top key": ('colour = 1\n', "colour: unknown key"),
    "unknown axis key": ('[[axes]]\nkey = "observer.eps1"\nvalues = [0.01]\nstep = 2\n', "axes.0.step: unknown key"),
    "key not in schema": ('[[axes]]\nkey = "observer.eps9"\nvalues = [0.01]\n', "observer.eps9: no such key"),
    "event index out of range": ('[[axes]]\nkey = "events.3.mass"\nvalues = [1.0]\n', "index 3 out of range"),
    "empty axis": ('[[axes]]\nkey = "observer.eps1"\nvalues = []\n', "empty axis"),
    "value the schema refuses": ('[[axes]]\nkey = "observer.eps1"\nvalues = [0.01, -0.002]\n',
                                 "point 1 (observer.eps1=-0.002): observer.eps1: Input should be greater than 0"),
    "event past the run": ('[[axes]]\nkey = "events.0.at"\nvalues = [100.0]\n', "point 0"),
    "control rate the plant refuses": ('[[axes]]\nkey = "simulation.control_rate"\nvalues = [1000.0, 300.0]\n',
                                       "point 1 (simulation.control_rate=300.0) [afb]: simulation.control_rate: "
                                       "300 Hz is not an integer divisor of the physics rate 2000 Hz"),
    "range and values": ('[[axes]]\nkey = "observer.eps1"\nvalues = [0.01]\nrange = [0.0, 1.0]\n', "not both"),
    "bad range": ('[[axes]]\nkey = "observer.eps1"\nrange = [0.0, 1.0]\ndistribution = "loguniform"\ncount = 3\n',
                  "positive low"),
    "unknown variant": ('variants = ["afb", "pid"]\n', "variants: 'pid' is not a variant"),
    "baseline not run": ('variants = ["afb"]\n', "baseline: 'no_afb' is not among"),
    "record past the points": ('record = [5]\n', "record: no point 5"),
    "zero seeds": ('seeds = 0\n', "seeds"),
    "perturbation axis out of range": ('[[axes]]\nkey = "plant_perturbation"\nvalues = [0.1, 1.5]\n',
                                       "axes.0.values: plant_perturbation is a fraction in [0, 1), got 1.5"),
    "perturbation set twice": ('plant_perturbation = 0.1\n[[axes]]\nkey = "plant_perturbation"\nvalues = [0.1]\n',
                               "axes.0.key: 'plant_perturbation' is already set by the file's plant_perturbation"),
    "perturbation tied": ('[[axes]]\nkey = ["plant_perturbation", "observer.eps1"]\nvalues = [0.1]\n',
                          "cannot be tied to other keys"),
    "perturbation and a plant axis": ('[[axes]]\nkey = "plant_perturbation"\nvalues = [0.1]\n'
                                      '[[axes]]\nkey = "plant.J"\nvalues = [[3.0, 1.5]]\n', "already set by"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_sweep_files_are_one_line_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture, case: str) -> None:
    body, needle = BAD[case]
    sw = _sweep(tmp_path, body)
    out = tmp_path / "out"
    assert main(["sweep", str(sw), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith(f"error: {sw}: ") and needle in err, err
    assert not out.exists()  # nothing runs, nothing is written


@pytest.mark.slow
def test_bad_base_and_flags(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    sw = _write(tmp_path / "s.toml", 'base = "nope.toml"\n')
    assert main(["sweep", str(sw)]) == 2
    assert "base: cannot read the base scenario" in capsys.readouterr().err
    assert main(["sweep", str(_sweep(tmp_path, "")), "--workers", "0"]) == 2
    assert "--workers: must be a positive integer" in capsys.readouterr().err
    assert main(["sweep", str(_sweep(tmp_path, "")), "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"]) == 2
    assert "--workers: not with --scheduler" in capsys.readouterr().err
    out = tmp_path / "out"
    assert main(["sweep", str(_sweep(tmp_path, "")), "--scheduler", "tcp://127.0.0.1:1", "--scheduler-timeout", "1",
                 "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--scheduler: cannot connect to tcp://127.0.0.1:1" in err
    assert not out.exists()  # no empty store left behind


def test_random_axes_are_seeded_and_in_range(tmp_path: Path) -> None:
    body = """seeds = 2
[[axes]]
key = ["controller.Upsilon.0", "controller.Upsilon.1"]
name = "Upsilon_J"
range = [1.0, 100.0]
distribution = "loguniform"
count = 3
"""
    a, b = load_sweep(_sweep(tmp_path, body)), load_sweep(_sweep(tmp_path, body, name="t.toml"))
    vals = sorted({p.values["Upsilon_J"] for p in a.points})
    assert len(vals) == 3 and all(1.0 <= v <= 100.0 for v in vals)
    assert [p.values for p in a.points] == [p.values for p in b.points]
    p = a.points[0]
    assert a.scenario_table(p)["controller"]["Upsilon"][:2] == [p.values["Upsilon_J"]] * 2
    assert len(a.points) == 6 and len(a.tasks()) == 6 * 3


def test_a_perturbation_axis_scales_each_seeds_draw(tmp_path: Path) -> None:
    """An axis on plant_perturbation: at 0 every seed runs the nominal plant; at 0.1 and 0.3 the same seed
    moves each parameter in the same direction, three times as far (common random numbers)."""
    sweep = load_sweep(_sweep(tmp_path, 'seeds = 2\n[[axes]]\nkey = "plant_perturbation"\nvalues = [0.0, 0.1, 0.3]\n'))
    by = {(p.values["plant_perturbation"], p.seed): p for p in sweep.points}
    assert len(by) == 6 and all("plant_perturbation" not in p.overrides for p in sweep.points)
    nominal = by[(0.0, 0)].plant
    assert by[(0.0, 1)].plant == nominal  # at 0, the nominal values, and every row has the columns
    for seed in (0, 1):
        for col, nom in nominal.items():
            d1, d3 = by[(0.1, seed)].plant[col] - nom, by[(0.3, seed)].plant[col] - nom
            assert abs(d1) <= 0.1 * abs(nom) + 1e-12 and d3 == pytest.approx(3 * d1, rel=1e-9, abs=1e-15)
    assert by[(0.1, 0)].plant != by[(0.1, 1)].plant
    assert sweep.scenario_table(by[(0.3, 1)])["plant"]["J"] == [by[(0.3, 1)].plant[f"plant.J.{j}"] for j in ("pan", "tilt")]


def _fake_rows(sweep, status: str = "failed") -> list[dict]:  # noqa: ANN001
    return [{"point": p.point, "seed": p.seed, "variant": v, **p.values, **p.plant, "status": status,
             "reason": "fake"} for p in sweep.points for v in sweep.variants]


@pytest.mark.slow
def test_store_resume_refuses_a_changed_sweep_and_force_keeps_old_until_complete(
        tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    sw = _sweep(tmp_path, 'seeds = 2\n[[axes]]\nkey = "observer.eps1"\nvalues = [0.004, 0.006]\n')
    out = tmp_path / "store"
    sweep = load_sweep(sw)
    store = open_store(out, sweep, resume=False, force=False)
    rows = _fake_rows(sweep)
    for r in rows[:5]:
        store.add(r)
    store.close()
    assert json.loads((out / "points.json").read_text())[1] == {
        "point": 0, "seed": 1, "values": {"observer.eps1": 0.004}, "plant": {},
        "overrides": {"observer.eps1": 0.004, "simulation.seed": 1}}
    # --resume: the set difference
    store = open_store(out, sweep, resume=True, force=False)
    assert len(list(_tasks(sweep, store))) == len(rows) - 5
    for r in rows:
        store.add(r)  # the first 5 again: ignored, never duplicated
    store.close()
    t = read_rows(out)
    keys = list(zip(t.column("point").to_pylist(), t.column("variant").to_pylist(), t.column("seed").to_pylist()))
    assert len(keys) == len(set(keys)) == len(rows) and read_manifest(out)["complete"]
    # without --resume or --force, an existing store is refused
    assert main(["sweep", str(sw), "--out", str(out)]) == 2
    assert "a sweep store exists" in capsys.readouterr().err
    # a changed sweep file is refused on --resume, with one line
    _write(sw, sw.read_text().replace("0.006", "0.007"))
    assert main(["sweep", str(sw), "--out", str(out), "--resume"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "changed since the sweep started" in err
    # --force: the old store stays until the new one is complete
    new = load_sweep(sw)
    store = open_store(out, new, resume=False, force=True)
    assert store.root == tmp_path / "store.partial"
    store.add(_fake_rows(new)[0])
    store.close()
    assert read_manifest(out)["sweep_sha256"] == sweep.sweep_sha256 and read_rows(out).num_rows == len(rows)
    with pytest.raises(Exception, match="unfinished --force sweep"):
        open_store(out, new, resume=False, force=True)
    store = open_store(out, new, resume=True, force=True)
    assert len(store.done) == 1
    for r in _fake_rows(new):
        store.add(r)
    assert store.close() == out and not (tmp_path / "store.partial").exists()
    assert read_manifest(out)["sweep_sha256"] == new.sweep_sha256 and read_rows(out).num_rows == len(rows)


def _children(pid: int) -> list:
    import psutil

    return psutil.Process(pid).children(recursive=True)


def _rows_on_disk(out: Path) -> int:
    try:
        return read_rows(out).num_rows
    except Exception:  # noqa: BLE001 - the manifest is not there yet
        return 0


def _wait(cond, timeout: float, what: str) -> None:  # noqa: ANN001
    t0 = time.monotonic()
    while not cond():
        if time.monotonic() - t0 > timeout:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.05)


@pytest.mark.slow
def test_local_cluster_killed_worker_ctrl_c_and_resume(tmp_path: Path) -> None:
    """A real LocalCluster with 2 worker processes: one worker is killed (its task reruns elsewhere), the
    sweep is interrupted with SIGINT (exit 130, finished rows kept), and --resume completes it with every
    (point, variant, seed) exactly once; the report is written; a point equals its in-process run."""
    sw = _sweep(tmp_path, """
variants = ["afb", "no_afb"]
baseline = "no_afb"
seeds = 6
plant_perturbation = 0.05
[[axes]]
key = "simulation.duration"
values = [2.0]
[[axes]]
key = "events.0.at"
values = [1.0]
[[axes]]
key = "observer.eps2"
values = [0.01, 0.015, 0.02, 0.03]
""")
    out = tmp_path / "store"
    cmd = [sys.executable, "-m", "pantilt_mj.cli", "sweep", str(sw), "--out", str(out), "--workers", "2"]
    env = dict(os.environ, PANTILT_MJ_SWEEP_FLUSH_S="0")  # every row reaches disk as it comes
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        _wait(lambda: _rows_on_disk(out) > 0, 240, "the first stored rows")
        workers = [c for c in _children(proc.pid) if "spawn_main" in " ".join(c.cmdline())]
        assert workers, "no worker processes found"
        workers[0].kill()  # the nanny restarts it; its task runs again
        n_before = _rows_on_disk(out)
        _wait(lambda: _rows_on_disk(out) > n_before, 240, "rows after the killed worker")
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    total = 4 * 6 * 2
    assert proc.returncode == 130, err
    kept = read_rows(out).num_rows
    assert 0 < kept < total, (kept, err)
    assert "interrupted" in err and "--resume" in err
    assert main(["sweep", str(sw), "--out", str(out), "--workers", "2", "--resume", "--no-progress"]) == 0
    t = read_rows(out)
    keys = list(zip(t.column("point").to_pylist(), t.column("variant").to_pylist(), t.column("seed").to_pylist()))
    assert len(keys) == len(set(keys)) == total
    assert set(keys) == set(load_sweep(sw).tasks())
    assert set(t.column("status").to_pylist()) == {"completed"}
    assert read_manifest(out)["complete"]
    rep = json.loads((out / "report.json").read_text())
    assert rep["pairs"]["afb"]["no_afb"]["pan_rms_e_deg"]["n"] == 4 * 6
    assert (out / "report.csv").is_file() and (out / "ratio_afb_over_no_afb_observer.eps2.png").is_file()
    # the cluster's row equals an in-process run of the same task
    sweep = load_sweep(sw)
    task = next(_tasks(sweep, open_store(tmp_path / "fresh", sweep, False, False)))
    mine = run_task(task)
    theirs = [r for r in t.to_pylist() if (r["point"], r["variant"], r["seed"]) ==
              (task["point"], task["variant"], task["seed"])][0]
    same = [k for k in mine if k.startswith(("pan_", "tilt_")) or k in ("status", "reason", "t_end")]
    assert {k: theirs[k] for k in same} == {k: mine[k] for k in same}
    assert (out / "points.json").is_file()


def test_progress_bar_on_stderr_counts_runs(capsys: pytest.CaptureFixture) -> None:
    from pantilt_mj.sweep.engine import _progress

    bar = _progress(8, 2, enabled=True)  # resumed: 2 of 8 already stored
    bar.update(1)
    bar.close()
    out, err = capsys.readouterr()
    assert out == "" and "3/8" in err and "run" in err
    assert _progress(8, 0, enabled=False) is None


def test_report_is_the_same_whatever_order_the_rows_finished_in(tmp_path: Path) -> None:
    import numpy as np

    from pantilt_mj.sweep.report import compute_report

    sw = _sweep(tmp_path, 'seeds = 6\nvariants = ["afb", "no_afb"]\n[[axes]]\nkey = "observer.eps1"\n'
                          'values = [0.004, 0.006]\n')
    sweep = load_sweep(sw)
    rng = np.random.default_rng(7)
    rows = _fake_rows(sweep, status="completed")
    for r in rows:
        r.update({f"{ax}_{c}": float(rng.uniform(0.5, 1.5)) for ax in ("pan", "tilt")
                  for c in ("worst_e_deg", "rms_e_deg", "rms_tau")})
    reports = []
    for name, order in (("a", rows), ("b", rows[::-1])):
        store = open_store(tmp_path / name, sweep, resume=False, force=False)
        for i, r in enumerate(order):
            store.add(r)
            if i % 5 == 0:
                store.flush()  # several files, in a different order each time
        store.close()
        rep = compute_report(tmp_path / name)
        del rep["store"]
        reports.append(rep)
    assert reports[0] == reports[1]
    s = reports[0]["pairs"]["afb"]["no_afb"]["pan_rms_e_deg"]
    assert s["n"] == 12 and s["ci"][0] < s["ratio"] < s["ci"][1]
    assert reports[0]["sensitivity"]["afb"]["no_afb"]["observer.eps1"]["pan_rms_e_deg"]["spread"] >= 0


def test_resume_refuses_a_changed_base_scenario(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    base = _write(tmp_path / "base.toml", PAYLOAD.read_text())
    sw = _sweep(tmp_path, 'seeds = 1\nvariants = ["no_afb"]\n', base=base)
    out = tmp_path / "store"
    open_store(out, load_sweep(sw), resume=False, force=False).close()
    _write(base, base.read_text().replace("mass = 0.5", "mass = 0.6"))
    assert main(["sweep", str(sw), "--out", str(out), "--resume"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "the base scenario" in err and "changed since the sweep started" in err


@pytest.mark.parametrize("name", slow_but_the_first(["seeds", "observer", "model_error"]))
def test_shipped_sweeps_validate(name: str) -> None:
    sweep = load_sweep(ROOT / "sweeps" / f"{name}.toml")
    assert sweep.spec.baseline == "no_afb"
    if name == "seeds":
        assert len({p.seed for p in sweep.points}) >= 32 and sweep.spec.plant_perturbation == 0.10
        assert {p.values["encoder.noise_counts"] for p in sweep.points} == {1.0}
        assert sweep.variants == ["afb", "no_afb", "afb_desired"]
    elif name == "model_error":  # the controllers' model error grows along the axis; the plant is drawn, the model not
        assert {p.values["plant_perturbation"] for p in sweep.points} == {0.0, 0.1, 0.2, 0.3}
        assert {"computed_torque", "adaptive_full", "dob", "afb_classic", "pd"} <= set(sweep.variants)
    else:
        assert "afb" in sweep.variants and set(sweep.columns) == {"observer.eps1", "observer.eps2", "Upsilon_J"}


def _short_sweep(tmp_path: Path, seeds: int = 2) -> Path:
    return _sweep(tmp_path, f'variants = ["afb", "no_afb"]\nseeds = {seeds}\n'
                            '[[axes]]\nkey = "simulation.duration"\nvalues = [0.4]\n'
                            '[[axes]]\nkey = "events.0.at"\nvalues = [0.2]\n')


def test_a_refused_run_is_a_failed_row_and_a_bug_is_not(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import pantilt_mj.runner
    import pantilt_mj.sweep.engine as engine
    from pantilt_mj.errors import UserError

    sweep = load_sweep(_short_sweep(tmp_path))
    task = next(_tasks(sweep, open_store(tmp_path / "store", sweep, False, False)))

    def refused(*a: object, **k: object) -> None:
        raise UserError("plant.m2: the model refuses 0")

    with monkeypatch.context() as m:
        m.setattr(pantilt_mj.runner, "run_variant", refused)
        row = run_task(task)
    assert row["status"] == "failed" and row["reason"] == "UserError: plant.m2: the model refuses 0"

    def bug(m: dict) -> dict:
        return m["no such key"]

    monkeypatch.setattr(engine, "metric_row", bug)
    with pytest.raises(KeyError, match="no such key"):
        run_task(task)


@pytest.mark.slow
def test_a_bug_in_the_row_code_ends_the_sweep_keeping_the_rows(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                                capsys: pytest.CaptureFixture) -> None:
    """On an in-process cluster (so the patched row code is the one the worker runs): the first two rows are
    stored, the third task's KeyError ends the sweep as an internal error (exit 4) with its traceback."""
    from distributed import LocalCluster

    import pantilt_mj.sweep.engine as engine

    real, calls = engine.metric_row, []

    def third_breaks(m: dict) -> dict:
        calls.append(1)
        return real(m) if len(calls) <= 2 else m["no such key"]

    monkeypatch.setattr(engine, "metric_row", third_breaks)
    monkeypatch.setenv("PANTILT_MJ_SWEEP_FLUSH_S", "0")
    sw, out = _short_sweep(tmp_path, seeds=3), tmp_path / "store"
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=":0") as cluster:
        assert main(["sweep", str(sw), "--out", str(out), "--scheduler", cluster.scheduler_address,
                     "--no-progress"]) == 4
    err = capsys.readouterr().err
    assert "Traceback" in err and "KeyError: 'no such key'" in err and "internal error" in err
    assert f"2 of 6 rows kept in {out}" in err
    t = read_rows(out)
    assert t.num_rows == 2 and set(t.column("status").to_pylist()) == {"completed"}


@pytest.mark.slow
def test_a_successful_two_worker_sweep_prints_no_traceback(tmp_path: Path) -> None:
    sw, out = _short_sweep(tmp_path, seeds=4), tmp_path / "store"
    proc = subprocess.run([sys.executable, "-m", "pantilt_mj.cli", "sweep", str(sw), "--out", str(out),
                           "--workers", "2", "--no-progress"], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr and "ERROR" not in proc.stderr and "Error" not in proc.stderr, proc.stderr
    assert read_rows(out).num_rows == 8 and "verdicts:" in proc.stdout


def test_an_axis_named_as_a_store_column_is_refused_before_any_run(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """An axis on plant.m2 without a name would be a second plant.m2 column beside the drawn plant's: the store
    could not hold the row (it ran every point, then exited 4 and left an unreadable store)."""
    base = ROOT / "scenarios" / "paper.toml"
    f = tmp_path / "m2.toml"
    f.write_text(f'base = "{base}"\nvariants = ["afb", "no_afb"]\n[[axes]]\nkey = "plant.m2"\nvalues = [1.0, 1.2]\n')
    assert main(["sweep", str(f), "--out", str(tmp_path / "out"), "--workers", "1", "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "axes.0: its column 'plant.m2' is also one of the store's own" in err
    assert not (tmp_path / "out").exists()
    f.write_text(f.read_text().replace('key = "plant.m2"', 'key = "plant.m2"\nname = "m2"'))
    assert list(load_sweep(f).columns) == ["m2"]


def test_the_specs_own_columns_are_the_stores_schema() -> None:
    from pantilt_mj.plant.model import JOINTS
    from pantilt_mj.sweep.spec import METRICS, ROW_FIELDS, perturbation_columns
    from pantilt_mj.sweep.store import row_schema

    own = {*ROW_FIELDS, *perturbation_columns(), *(f"{ax}_{m}" for ax in JOINTS for m in METRICS)}
    assert set(row_schema({}).names) == own
