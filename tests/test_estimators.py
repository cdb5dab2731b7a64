"""The estimator report on eq (42): CHGO against finite differences."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from pantilt_mj.sensing.encoder import EncoderConfig
from pantilt_mj.errors import UserError
from pantilt_mj.sensing.estimators import EstimatorReport, estimator_report, format_report
from pantilt_mj.sensing.observer import ObserverConfig

DT = 1e-3


@pytest.fixture(scope="module")
def report() -> EstimatorReport:
    """Default encoder (16384 counts/rev, no noise), default gains, eq (42), 20 s, skip 3 s."""
    return estimator_report(duration=20.0, skip=3.0)


@pytest.mark.parametrize("joint", [0, 1])
def test_chgo_beats_finite_differences(report: EstimatorReport, joint: int) -> None:
    chgo, diff = report.get("chgo", joint), report.get("backdiff", joint)
    assert chgo.acc_rms * 100 <= diff.acc_rms, (chgo.acc_rms, diff.acc_rms)
    assert chgo.vel_rms * 5 <= diff.vel_rms, (chgo.vel_rms, diff.vel_rms)
    assert chgo.acc_rms < report.get("filtdiff", joint).acc_rms


def test_lags_match_theory(report: EstimatorReport) -> None:
    """Known lags: CHGO velocity (β1/β2)ε1 − dt/2, acceleration (β1/β2)ε1 + (β3/β4)ε2 − dt/2
    (the −dt/2 is the ZOH timing, see observer.py); backward difference dt/2;
    single HGO (β1/β2)ε1 − dt/2 (its position filter adds nothing)."""
    c = ObserverConfig()
    v_lag = c.beta1 / c.beta2 * c.eps1 - DT / 2
    a_lag = v_lag + c.beta3 / c.beta4 * c.eps2
    for j in (0, 1):
        chgo = report.get("chgo", j)
        assert chgo.vel_lag == pytest.approx(v_lag, abs=2e-4)
        assert chgo.acc_lag == pytest.approx(a_lag, abs=1e-3)
        assert report.get("backdiff", j).vel_lag == pytest.approx(DT / 2, abs=5e-5)
        assert report.get("hgo", j).vel_lag == pytest.approx(v_lag, abs=5e-4)
        assert math.isnan(report.get("hgo", j).acc_rms)


def test_backward_difference_error_is_quantization_over_dt(report: EstimatorReport) -> None:
    """Quantization error ~ uniform(−Δ, 0) per sample, nearly independent at ≥ 1 count per
    tick: the backward difference's velocity error std is √2·Δ/√12/dt ≈ 0.157 rad/s and
    its worst case one count per tick, Δ/dt = 0.383 rad/s (the lag part, ≈ dt/2·q̈, is small)."""
    delta = 2 * math.pi / 16384
    for j in (0, 1):
        r = report.get("backdiff", j)
        assert r.vel_rms == pytest.approx(math.sqrt(2 / 12) * delta / DT, rel=0.1)
        assert r.vel_max == pytest.approx(delta / DT, rel=0.02)


def test_format_and_json(report: EstimatorReport) -> None:
    text = format_report(report)
    lines = text.splitlines()
    assert any("vel RMS [rad/s]" in ln and "acc RMS [rad/s²]" in ln and "lag [ms]" in ln for ln in lines)
    assert sum(ln.startswith("CHGO") for ln in lines) == 2
    assert len({len(ln) for ln in lines if ln.startswith(("CHGO", "HGO", "backward", "filtered"))}) <= 2
    d = report.to_dict()
    s = json.dumps(d, allow_nan=False)
    back = json.loads(s)
    assert len(back["rows"]) == 8
    assert back["rows"][0]["estimator"] == "chgo" and back["rows"][0]["vel_rms"] == report.rows[0].vel_rms
    hgo = [r for r in back["rows"] if r["estimator"] == "hgo"]
    assert all(r["acc_rms"] is None for r in hgo)
    # what a stored result holds prints the same report again (docs/sensing.md's blocks are rendered so)
    assert format_report(EstimatorReport.from_dict(back)) == text


def test_noise_seeded_and_hurts() -> None:
    enc = EncoderConfig(noise_counts=1.0)
    a = estimator_report(encoder_config=enc, duration=4.0, skip=1.0, seed=1)
    b = estimator_report(encoder_config=enc, duration=4.0, skip=1.0, seed=1)
    c = estimator_report(encoder_config=enc, duration=4.0, skip=1.0, seed=2)
    quiet = estimator_report(duration=4.0, skip=1.0)
    assert a.rows == b.rows
    assert a.get("chgo", 0).acc_rms != c.get("chgo", 0).acc_rms
    assert a.get("chgo", 0).acc_rms > 2 * quiet.get("chgo", 0).acc_rms


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"dt": 0.0}, "dt"),
        ({"duration": -1.0}, "duration"),
        ({"skip": float("nan")}, "skip"),
        ({"duration": 2.0, "skip": 3.0}, "skip"),
    ],
)
def test_bad_arguments(kwargs: dict, field: str) -> None:
    with pytest.raises(UserError, match=rf"^{field}: "):
        estimator_report(**kwargs)


def test_latency_shows_up_as_lag() -> None:
    """Five samples of encoder latency add 5 ms to every estimator's lag."""
    base = estimator_report(duration=4.0, skip=1.0)
    late = estimator_report(encoder_config=EncoderConfig(latency_samples=5), duration=4.0, skip=1.0)
    for name in ("chgo", "backdiff"):
        assert late.get(name, 0).vel_lag - base.get(name, 0).vel_lag == pytest.approx(5e-3, abs=1e-4)
    assert np.isfinite(late.get("chgo", 1).acc_lag)
