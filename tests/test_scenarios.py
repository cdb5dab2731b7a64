"""The scenario library end to end: every file's [expect] holds, the robustness table, divergence, Ctrl-C.

Every file in scenarios/ meets its [expect] checks on the library experiment's stored runs
(results/library.json: every file's variants as ``compare --check`` runs them, about 90 s on 2 cores);
``pantilt-mj experiments verify`` reruns a sample of those runs to the bit on every commit.
"""

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pantilt_mj import runner
from pantilt_mj.cli.app import main
from pantilt_mj.sim.loop import Action

ROOT = Path(__file__).resolve().parent.parent
LIBRARY = sorted(p for p in (ROOT / "scenarios").glob("*.toml") if p.name != "paper.toml")


def test_library_is_complete():
    names = {p.stem for p in LIBRARY}
    assert {"payload_step", "friction_drift", "periodic_disturbance", "aperiodic_disturbance", "noisy_encoder",
            "coarse_encoder", "encoder_dropout", "period_mismatch", "torque_limit", "unstable_gains",
            "compliance", "backlash", "actuator_lag", "torque_ripple"} <= names


@pytest.fixture(scope="module")
def stored_library():
    from pantilt_mj.experiments.results import load_all

    return load_all(["library"], ROOT)


@pytest.mark.parametrize("path", LIBRARY, ids=[p.stem for p in LIBRARY])
def test_scenario_expectations_hold(path, stored_library):
    """Every [expect] check holds on the library experiment's stored runs of the file (``compare --check``'s
    checks, from the same compare summary); ``experiments verify`` reruns a sample of those runs to the bit
    on each commit, and ``experiments run library`` all of them."""
    from pantilt_mj.experiments.compare import compared

    c = compared(stored_library, "library", path.name)
    assert c.checks and all(ok for _m, ok, _d in c.checks), [(m, d) for m, ok, d in c.checks if not ok]
    for v, m in c.summary["variants"].items():
        assert m["status"] in ("completed", "diverged"), (v, m["status"])


def test_unstable_gains_diverge_exit_3_with_time_reason_and_metrics(tmp_path, capsys):
    path = ROOT / "scenarios" / "unstable_gains.toml"
    assert main(["run", str(path), "--out", str(tmp_path), "--no-record"]) == 3
    err = capsys.readouterr().err
    assert "unstable_gains [afb]: diverged at t = " in err and "torque limit" in err
    m = json.loads((tmp_path / "unstable_gains" / "afb" / "metrics.json").read_text())
    assert m["status"] == "diverged" and m["reason"] and 0 < m["t_end"] < 1.0
    assert m["ticks"] == round(m["t_end"] * 1000) + 1
    for ax in ("pan", "tilt"):
        a = m["axes"][ax]
        assert all(a[k] is not None for k in ("worst_e_deg", "rms_e_deg", "rms_tau", "J_hat", "Fs_hat"))
    assert m["timing"]["wall_s"] > 0 and m["events"] == []


@pytest.mark.slow
def test_robustness_table_over_several_scenarios(tmp_path, capsys):
    names = ("periodic_disturbance", "encoder_dropout", "unstable_gains")
    files = [str(ROOT / "scenarios" / f"{n}.toml") for n in names]
    code = main(["compare", *files, "--duration", "0.5", "--out", str(tmp_path), "--no-record", "--no-progress"])
    out = capsys.readouterr().out
    assert code == 0  # unstable_gains diverges as its [expect] says; nothing else diverges in 0.5 s
    assert "Robustness:" in out and "Table 1." not in out
    for name in names:
        assert name in out and (tmp_path / name / "compare.json").is_file()
    assert "diverged† 0.047s" in out and "† as the scenario expects" in out
    rows = list(csv.DictReader((tmp_path / "robustness.csv").open()))
    assert [r["variant"] for r in rows if r["scenario"] == names[0]] == ["afb", "no_afb", "afb_desired",
                                                                         "afb/no_afb", "afb_desired/no_afb"]
    data = json.loads((tmp_path / "robustness.json").read_text())
    assert [e["scenario"] for e in data["scenarios"]] == list(names)
    first = data["scenarios"][0]
    for v in ("afb", "afb_desired"):
        assert first["ratios_over_no_afb"][v]["pan_rms_e_deg"] == pytest.approx(
            first["variants"][v]["pan_rms_e_deg"] / first["variants"]["no_afb"]["pan_rms_e_deg"])
    assert data["scenarios"][2]["ratios_over_no_afb"]["afb"] is None  # diverged runs: no ratio
    # encoder_dropout's first event (10 s) is past the shortened run: its window is empty, reported as n/a
    assert data["scenarios"][1]["variants"]["afb"]["pan_rms_e_deg"] is None
    # where the torque goes, whole run: in the JSON, the CSV and the printed table
    v = first["variants"]["afb"]
    assert v["whole_pan_chatter_tau"] > 0 and v["whole_pan_J_hat_min"] <= v["whole_pan_J_hat_max"]
    assert first["variants"]["no_afb"]["whole_pan_J_hat_min"] is None
    assert rows[0]["whole_tilt_tau_peak_hz"] and "--wide" in out  # the printed table fits 100 columns
    main(["compare", *files, "--duration", "0.5", "--out", str(tmp_path), "--no-record", "--no-progress", "--wide",
          "--force"])
    wide = capsys.readouterr().out
    assert "pan chatter τ" in wide and "Ĵ max" in wide and "diverged at 0.047 s" in wide and "as expected" in wide


def _interrupt_at(monkeypatch, nth_run: int, tick: int) -> None:
    """Ctrl-C (KeyboardInterrupt from an Action) at ``tick`` of the ``nth_run``-th run (1-based)."""
    real = runner.compile_events
    count = {"n": 0}

    def ctrl_c(loop, k):  # noqa: ANN001
        raise KeyboardInterrupt

    def compile_events(*args, **kwargs):  # noqa: ANN002, ANN003
        actions, dist = real(*args, **kwargs)
        count["n"] += 1
        if count["n"] == nth_run:
            actions = [*actions, Action(tick=tick, apply=ctrl_c, label="Ctrl-C")]
        return actions, dist

    monkeypatch.setattr(runner, "compile_events", compile_events)


def test_ctrl_c_in_a_multi_scenario_compare_keeps_every_result(tmp_path, capsys, monkeypatch):
    """Ctrl-C: everything the command made goes to *.partial.* files; nothing under the results' names."""
    files = [str(ROOT / "scenarios" / f) for f in ("torque_limit.toml", "payload_step.toml")]
    # every variant is built once before any run (6 builds), then once per run: the 2nd run of payload_step
    _interrupt_at(monkeypatch, nth_run=6 + 5, tick=321)
    code = main(["compare", *files, "--duration", "1.0", "--out", str(tmp_path), "--no-record", "--no-progress"])
    err = capsys.readouterr().err
    assert code == 130 and "interrupted" in err and "previous results untouched" in err
    assert not list(tmp_path.rglob("compare.json")) and not list(tmp_path.rglob("metrics.json"))
    done = json.loads((tmp_path / "torque_limit" / "compare.partial.json").read_text())
    assert set(done["variants"]) == {"afb", "no_afb", "afb_desired"} and "status" not in done
    first = json.loads((tmp_path / "payload_step" / "afb" / "metrics.partial.json").read_text())
    assert first["status"] == "completed" and first["ticks"] == 1000
    part = json.loads((tmp_path / "payload_step" / "no_afb" / "metrics.partial.json").read_text())
    assert part["status"] == "interrupted" and part["ticks"] == 321 and part["t_end"] == pytest.approx(0.320)
    assert not (tmp_path / "payload_step" / "afb_desired").exists()
    partial = json.loads((tmp_path / "payload_step" / "compare.partial.json").read_text())
    assert partial["status"] == "interrupted" and set(partial["variants"]) == {"afb", "no_afb"}
    rob = json.loads((tmp_path / "robustness.partial.json").read_text())
    assert [e["status"] for e in rob["scenarios"]] == ["finished", "interrupted"]
    assert list(csv.DictReader((tmp_path / "robustness.partial.csv").open()))
    assert not list(tmp_path.rglob(".*"))  # no temporary files


def test_ctrl_c_in_run_writes_the_partial_metrics(tmp_path, capsys, monkeypatch):
    _interrupt_at(monkeypatch, nth_run=2, tick=250)  # the build before the run, then the run
    path = ROOT / "scenarios" / "friction_drift.toml"
    assert main(["run", str(path), "--out", str(tmp_path), "--no-record"]) == 130
    assert "interrupted at t = 0.249 s" in capsys.readouterr().err
    m = json.loads((tmp_path / "friction_drift" / "afb" / "metrics.partial.json").read_text())
    assert m["status"] == "interrupted" and m["ticks"] == 250 and m["reason"] == "interrupted by the user"
    assert len(m["events"]) == 4
    assert not (tmp_path / "friction_drift" / "afb" / "metrics.json").exists()


@pytest.mark.slow
@pytest.mark.skipif(os.name != "posix", reason="SIGINT to a child process")
def test_sigint_to_a_compare_subprocess(tmp_path):
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "pantilt_mj.cli", "compare", str(ROOT / "scenarios" / "paper.toml"),
           "--out", str(out), "--no-record", "--no-progress"]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    staged = out / "paper" / "afb"
    deadline = time.monotonic() + 120
    while not list(staged.glob(".metrics.tmp-*.json")) and p.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    time.sleep(0.3)  # into the second variant's run
    p.send_signal(signal.SIGINT)
    stdout, stderr = p.communicate(timeout=60)
    assert p.returncode == 130, stderr
    assert "Traceback" not in stderr and "interrupted" in stderr
    assert json.loads((staged / "metrics.partial.json").read_text())["status"] == "completed"
    for f in out.rglob("*.json"):
        json.loads(f.read_text())  # every file written is whole
    second = out / "paper" / "no_afb" / "metrics.partial.json"
    assert second.is_file() and json.loads(second.read_text())["status"] in ("interrupted", "completed")
    assert not list(out.rglob(".*")) and not list(out.rglob("compare.json"))


def test_progress_bar_goes_to_stderr_and_only_when_enabled(capsys):
    from pantilt_mj.cli.common import Progress

    bar = Progress(10.0, enabled=True)
    on_chunk = bar.start("paper [afb]", 0.001)
    on_chunk(None, 0, 4000)
    on_chunk(None, 0, 9000)  # past the total (a run has one tick more than its length): clamped
    assert bar.bar.n == pytest.approx(10.0)
    bar.finish(10.0)
    bar.say("a status line")
    bar.close()
    out, err = capsys.readouterr()
    assert "sim s" in err and "paper [afb]" in err and "10/10" in err
    assert out == "a status line\n"
    off = Progress(10.0, enabled=False)
    assert off.start("x", 0.001) is None
    off.say("plain")
    off.close()
    out, err = capsys.readouterr()
    assert out == "plain\n" and err == ""


def test_compare_shows_no_bar_when_stderr_is_not_a_tty(tmp_path, capsys):
    path = ROOT / "scenarios" / "coarse_encoder.toml"
    assert main(["compare", str(path), str(ROOT / "scenarios" / "unstable_gains.toml"), "--duration", "0.2",
                 "--out", str(tmp_path), "--no-record"]) == 0
    assert "sim s" not in capsys.readouterr().err
