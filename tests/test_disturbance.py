"""The disturbance-only metrics: a run with torque events is paired with its undisturbed twin."""
import json
from pathlib import Path

import numpy as np
import pytest

from pantilt_mj.cli.app import main
from pantilt_mj.runner import compare_summary, run_variant, undisturbed
from pantilt_mj.output.report import robustness_entry
from pantilt_mj.scenario.schema import load_scenario
from pantilt_mj.sweep.engine import metric_row

ROOT = Path(__file__).resolve().parent.parent
KEYS = ("rms_e_deg", "worst_e_deg", "rms_tau")


@pytest.fixture(scope="module")
def periodic():
    sc = load_scenario(ROOT / "scenarios" / "periodic_disturbance.toml")
    return sc, {v: run_variant(sc, v, duration=0.6) for v in ("afb", "no_afb")}


def test_the_block_is_the_paired_difference_with_the_twin(periodic):
    sc, runs = periodic
    twin = undisturbed(sc)
    assert twin is not None and twin.events == [] and len(sc.events) == 2
    base = run_variant(twin, "no_afb", duration=0.6)
    assert all("disturbance" not in a for a in base.metrics["axes"].values())
    rec, rec0 = runs["no_afb"].record, base.record
    de = np.degrees(rec0["q"] - rec["q"])
    dtau = rec["tau"] - rec0["tau"]
    for j, ax in enumerate(("pan", "tilt")):
        d = runs["no_afb"].metrics["axes"][ax]["disturbance"]
        assert d["rms_e_deg"] == pytest.approx(float(np.sqrt(np.mean(de[:, j] ** 2))), rel=1e-12)
        assert d["worst_e_deg"] == pytest.approx(float(np.max(np.abs(de[:, j]))), rel=1e-12)
        assert d["rms_tau"] == pytest.approx(float(np.sqrt(np.mean(dtau[:, j] ** 2))), rel=1e-12)
        assert 0 < d["rms_e_deg"] <= d["worst_e_deg"] and d["rms_tau"] > 0
    # the disturbance is not the whole error: the twin's own tracking error is taken out
    assert runs["no_afb"].metrics["axes"]["pan"]["disturbance"]["rms_e_deg"] != pytest.approx(
        runs["no_afb"].metrics["axes"]["pan"]["rms_e_deg"])


def test_a_scenario_without_torque_events_has_no_block():
    sc = load_scenario(ROOT / "scenarios" / "payload_step.toml")  # a plant change, not a torque disturbance
    assert sc.events and undisturbed(sc) is None
    m = run_variant(sc, "afb", duration=0.2).metrics
    assert all("disturbance" not in a for a in m["axes"].values())


def test_compare_robustness_and_sweep_rows_carry_it(periodic):
    sc, runs = periodic
    summary = compare_summary(sc, runs)
    for ax in ("pan", "tilt"):
        r = summary["ratios"]["afb"][ax]["disturbance"]
        a, b = runs["afb"].metrics["axes"][ax]["disturbance"], runs["no_afb"].metrics["axes"][ax]["disturbance"]
        assert all(r[k] == pytest.approx(a[k] / b[k]) for k in KEYS)
    entry = robustness_entry(sc, summary)
    assert entry["variants"]["afb"]["dist_pan_rms_e_deg"] == runs["afb"].metrics["axes"]["pan"]["disturbance"]["rms_e_deg"]
    assert entry["ratios_over_no_afb"]["afb"]["dist_tilt_rms_tau"] == pytest.approx(
        summary["ratios"]["afb"]["tilt"]["disturbance"]["rms_tau"])
    row = metric_row(runs["afb"].metrics)
    assert row["pan_disturbance_worst_e_deg"] == runs["afb"].metrics["axes"]["pan"]["disturbance"]["worst_e_deg"]
    assert metric_row({**runs["afb"].metrics, "axes": {ax: {k: v for k, v in a.items() if k != "disturbance"}
                                                       for ax, a in runs["afb"].metrics["axes"].items()}}
                      )["tilt_disturbance_rms_e_deg"] is None


def test_run_writes_the_block_to_metrics_json(tmp_path):
    assert main(["run", "periodic_disturbance", "--variant", "no_afb", "--duration", "0.3", "--out", str(tmp_path),
                 "--no-record"]) == 0
    m = json.loads((tmp_path / "periodic_disturbance" / "no_afb" / "metrics.json").read_text())
    assert set(m["axes"]["tilt"]["disturbance"]) == set(KEYS)
