"""Eq (42): closed-form derivatives, periodicity, both readings of the envelope."""

import numpy as np
import pytest

from pantilt_mj.trajectory import PaperTrajectory


@pytest.mark.parametrize("start", ["smooth", "printed"])
def test_derivatives_match_finite_differences(start):
    tr = PaperTrajectory(start=start)
    t = np.linspace(0.05, 20.0, 997)
    h = 1e-5
    s, sp, sm = tr.sample(t), tr.sample(t + h), tr.sample(t - h)
    for f, df in (("q", "qd"), ("qd", "qdd"), ("qdd", "qddd")):
        fd = (getattr(sp, f) - getattr(sm, f)) / (2 * h)  # central difference, O(h²) ≈ 1e-10
        np.testing.assert_allclose(getattr(s, df), fd, atol=1e-6, rtol=1e-6)


@pytest.mark.parametrize("start", ["smooth", "printed"])
def test_periodic_after_start(start):
    tr = PaperTrajectory(start=start)
    assert tr.period == 2 * np.pi
    t = np.linspace(4.0, 40.0, 1001)
    a, b = tr.sample(t), tr.sample(t + tr.period)
    for f in ("q", "qd", "qdd"):
        np.testing.assert_allclose(getattr(a, f), getattr(b, f), atol=1e-9, rtol=0)


def test_smooth_start_is_at_rest_and_printed_is_not():
    s = PaperTrajectory().sample(np.array([0.0]))
    assert np.all(s.q == 0) and np.all(s.qd == 0) and np.all(s.qdd == 0)
    p = PaperTrajectory(start="printed").sample(np.array([0.0]))
    assert np.all(np.abs(p.qd) > 1.0)  # q̇_d(0) = 2 a_i cos(0)·... ≠ 0 as printed


def test_known_values():
    # q_d1(π/2) = (2 + 0.2)·sin(1)·(1 − e^{−0.6 (π/2)³})
    t = np.pi / 2
    s = PaperTrajectory().sample(np.array([t]))
    env = 1 - np.exp(-0.6 * t**3)
    assert s.q[0, 0] == pytest.approx(2.2 * np.sin(1.0) * env, rel=1e-14)
    assert s.q[0, 1] == pytest.approx(1.2 * np.sin(1.0) * env, rel=1e-14)


def test_bad_start():
    with pytest.raises(ValueError, match="start"):
        PaperTrajectory(start="sudden")
