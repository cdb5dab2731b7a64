"""Long runs in bounded memory (issue 21): a windowed run gives the whole-record metrics, durations are
bounded, the chatter estimate of a long run."""
import json
import resource
import math
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from pantilt_mj.errors import UserError
from pantilt_mj.runner import MAX_TICKS, build_loop, run_ticks, run_variant
from pantilt_mj.scenario.schema import load_scenario
from pantilt_mj.sim.metrics import MetricsStream, compute_metrics
from marks import slow_but_the_first

ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]


def _leaves(prefix: str, obj: object, out: dict) -> dict:
    if isinstance(obj, dict):
        for k, v in obj.items():
            _leaves(f"{prefix}.{k}", v, out)
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            _leaves(f"{prefix}.{i}", v, out)
    else:
        out[prefix] = obj
    return out


def _assert_close(a: dict, b: dict, rel: float) -> None:
    fa, fb = _leaves("", a, {}), _leaves("", b, {})
    assert sorted(fa) == sorted(fb)
    for k, x in fa.items():
        y = fb[k]
        if isinstance(x, float) and isinstance(y, float):
            assert abs(x - y) <= rel * abs(x), (k, x, y)
        else:
            assert x == y, (k, x, y)


@pytest.mark.parametrize("name,engine", slow_but_the_first([("paper", "compiled"), ("aperiodic_disturbance", "python")]))
def test_a_windowed_run_gives_the_whole_records_metrics(name, engine):
    # 15 s: 7 windows of 2 s, periods of 2π s straddle them; the second scenario has torque events
    sc = load_scenario(ROOT / "scenarios" / f"{name}.toml")
    sc.simulation.engine = engine
    v = next(iter(sc.variants))
    whole = run_variant(sc, v, duration=15.0)
    windowed = run_variant(sc, v, duration=15.0, keep_record=False)
    assert whole.record is not None and windowed.record is None
    strip = lambda m: {k: x for k, x in m.items() if k != "timing"}  # noqa: E731
    _assert_close(strip(whole.metrics), strip(windowed.metrics), 1e-9)
    assert whole.metrics["periods"] == 2 and whole.metrics["chatter_method"] == "exact"


@pytest.mark.parametrize("engine", slow_but_the_first(["compiled", "python"]))
def test_windows_of_a_noisy_run_are_the_whole_record_to_the_bit(engine):
    # the encoder's and the acceleration sensor's noise are drawn window by window from the same streams,
    # and each tick reads its window's row: the windows laid end to end are the whole run's record
    sc = load_scenario(ROOT / "scenarios" / "accel_sensor.toml")
    sc.simulation.engine = engine
    sc.encoder.noise_counts = 2.0
    sc.sensing.noise_density = 0.05
    sc.sensing.latency_ticks = 3
    whole = run_variant(sc, "afb", duration=4.5).record
    windows = []
    run_variant(sc, "afb", duration=4.5, keep_record=False, sinks=[lambda r: windows.append(r.rows(0, r.size))])
    assert [w.first for w in windows] == [0, 2000, 4000]
    data = np.concatenate([w.data for w in windows])
    assert data.shape == whole.data[:whole.size].shape and np.array_equal(data, whole.data[:whole.size])
    quiet = run_variant(sc.model_copy(update={"sensing": sc.sensing.model_copy(update={"noise_density": 0.0})}),
                        "afb", duration=4.5).record
    assert not np.array_equal(quiet["qdd_hat"], whole["qdd_hat"])  # the sensor's noise reached the estimates


def test_sinks_see_every_tick_once_in_order():
    sc = load_scenario(ROOT / "scenarios" / "paper.toml")
    seen = []
    run_variant(sc, "afb", duration=5.0, keep_record=False, sinks=[lambda r: seen.append((r.first, r.size, r.t[0]))])
    assert [f for f, _, _ in seen] == list(range(0, 5000, 2000))
    assert sum(s for _, s, _ in seen) == 5000
    assert all(t0 == f * 1e-3 for f, _, t0 in seen)


def test_a_duration_beyond_a_float_tick_count_is_refused_and_a_long_one_is_not_sampled_up_front():
    sc = load_scenario(ROOT / "scenarios" / "paper.toml")
    with pytest.raises(UserError, match="--duration: .*2\\*\\*53"):
        run_ticks(sc, 1e13)
    assert run_ticks(sc, 1e12) == 10**15 < MAX_TICKS
    loop = build_loop(sc, "afb", duration=1e12, keep_record=False)  # nothing of 10**15 ticks is allocated
    assert loop.ticks == 10**15 and loop.record.capacity == 2000


@pytest.mark.slow
def test_the_welch_chatter_estimate_of_a_long_run_is_near_the_exact_spectrum():
    sc = load_scenario(ROOT / "scenarios" / "paper.toml")
    rec = run_variant(sc, "afb", duration=140.0).record
    exact = compute_metrics(rec, 2 * math.pi, np.ones(2), np.ones(2), np.full(2, 40.0))
    stream = MetricsStream(2, 1e-3, 2 * math.pi, np.full(2, 40.0), exact_chatter_ticks=1000)
    stream(rec)
    welch = stream.metrics(np.ones(2), np.ones(2))
    assert exact["chatter_method"] == "exact" and welch["chatter_method"] == "welch"
    for ax in ("pan", "tilt"):
        a, b = exact["axes"][ax]["chatter_tau"], welch["axes"][ax]["chatter_tau"]
        assert abs(b - a) <= 0.05 * a, (ax, a, b)
        assert welch["axes"][ax]["rms_e_deg"] == exact["axes"][ax]["rms_e_deg"]


CLI = [sys.executable, "-m", "pantilt_mj.cli"]
PAPER = ROOT / "scenarios" / "paper.toml"


@pytest.mark.slow
def test_connect_to_no_viewer_gives_up_within_the_timeout_in_one_line(tmp_path):
    t0 = time.monotonic()
    p = subprocess.run([*CLI, "run", str(PAPER), "--duration", "0.1", "--out", str(tmp_path / "o"),
                        "--connect", "rerun+http://127.0.0.1:1/proxy", "--connect-timeout", "2"],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: --connect:") and "within 2 s" in lines[0], p.stderr
    assert time.monotonic() - t0 < 60
    assert not (tmp_path / "o").exists()  # no stub, no folder


@pytest.mark.slow
def test_a_huge_duration_is_refused_with_a_recording_and_runs_in_bounded_memory_without(tmp_path):
    out = tmp_path / "o"
    def a_gigabyte() -> None:  # the room the run's recording may have (a file size limit: any disk is too big)
        resource.setrlimit(resource.RLIMIT_FSIZE, (10**9, 10**9))

    p = subprocess.run([*CLI, "run", str(PAPER), "--duration", "1e5", "--out", str(out)],
                       capture_output=True, text=True, timeout=120, preexec_fn=a_gigabyte)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: --duration: a 100000 s recording"), p.stderr
    assert not out.exists()
    p = subprocess.run([*CLI, "run", str(PAPER), "--duration", "1e12", "--no-record", "--out", str(out)],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and "1e+12 s is 1e+15 control ticks at 1000 Hz; a run must be at most" in p.stderr
    assert not out.exists(), p.stderr
    # without a recording the longest run allowed (28 h) starts (the estimate line comes first), and Ctrl-C
    # stops it with partial results
    p = subprocess.Popen([*CLI, "run", str(PAPER), "--duration", "1e5", "--no-record", "--out", str(out)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    first = p.stderr.readline()
    assert "100000 s simulated" in first, first
    time.sleep(8.0)
    assert p.poll() is None
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    assert "Traceback" not in err and "RMS e" in err
    m = json.loads((out / "paper" / "afb" / "metrics.partial.json").read_text())
    assert m["status"] == "interrupted" and m["ticks"] > 0 and m["axes"]["pan"]["rms_e_deg"] > 0


@pytest.mark.slow
def test_run_prints_its_headline_figures(tmp_path):
    p = subprocess.run([*CLI, "run", str(PAPER), "--duration", "0.5", "--no-record", "--out", str(tmp_path)],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    m = json.loads((tmp_path / "paper" / "afb" / "metrics.json").read_text())
    line = p.stdout.splitlines()[1]
    assert line.startswith("  pan: RMS e ") and f"RMS τ {m['axes']['tilt']['rms_tau']:.4g} N·m" in line, p.stdout


@pytest.mark.slow
def test_the_soak_for_20_periods_completes_and_learns():
    # scenarios/long/soak.toml is 1000 periods; CI runs its first 20 (the full run: docs/long-runs.md)
    sc = load_scenario(ROOT / "scenarios" / "long" / "soak.toml")
    assert sc.simulation.duration == pytest.approx(1000 * 2 * math.pi)
    for v in ("afb", "no_afb"):
        m = run_variant(sc, v, duration=20 * 2 * math.pi, keep_record=False).metrics
        assert m["status"] == "completed" and m["periods"] == 20
        pan = m["axes"]["pan"]
        assert pan["last_periods"]["periods"] == 20
        curve = pan["rms_e_deg_per_period"]
        assert curve[-1] < curve[0]  # it learns
        assert pan["last_periods"]["rms_e_deg"] == pytest.approx(math.sqrt(np.mean(np.square(curve))), rel=1e-12)
