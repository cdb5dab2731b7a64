"""The hybrid law's parts against known answers (eq 14, 21-25, 33)."""

import numpy as np
import pytest

from pantilt_mj.errors import UserError
from pantilt_mj.hybrid import HybridLaw, LawConfig, gain_check

DT = 1e-3


def make(period=5 * DT, alpha=(1e9, 1e9), tau_max=(1e9, 1e9), **kw):
    return HybridLaw(LawConfig(**kw), n=2, dt=DT, period=period, alpha=np.array(alpha), tau_max=np.array(tau_max))


def test_learning_memory_returns_the_value_one_period_earlier_saturated():
    law = make(period=5 * DT, alpha=(0.05, 0.02), K2=(0.5, 0.25))
    rng = np.random.default_rng(0)
    th, learn = [], []
    for k in range(40):
        est, des = rng.normal(size=(3, 2)) * 0.01, rng.normal(size=(3, 2)) * 0.01
        out = law.update(k, est, des).copy()
        r = out[1]
        edd = des[2] - est[2]
        learn.append(np.array(law.config.K1) * r + np.array(law.config.K2) * edd)
        th.append(out[3])
    th, learn = np.array(th), np.array(learn)
    np.testing.assert_array_equal(th[:5], learn[:5])  # before t = T the delayed term is 0
    expected = np.clip(th[:-5], -np.array([0.05, 0.02]), np.array([0.05, 0.02])) + learn[5:]
    np.testing.assert_array_equal(th[5:], expected)  # eq (22), (25), exactly


def test_fractional_period_interpolates():
    law = make(period=4.25 * DT, K1=(1.0, 1.0), K2=(0.0, 0.0), Gamma1=(1.0, 1.0), Gamma2=(0.0, 0.0))
    th = []
    for k in range(20):
        est = np.zeros((3, 2))
        des = np.zeros((3, 2))
        des[1] = 1.0 if k == 3 else 0.0  # one impulse in ė → r_h = 1 at tick 3 only
        th.append(law.update(k, est, des)[3].copy())
    th = np.array(th)[:, 0]
    # the impulse stored at tick 3 comes back at t = 3 dt + 4.25 dt, i.e. split 0.75/0.25 over ticks 7 and 8
    assert th[7] == pytest.approx(0.75) and th[8] == pytest.approx(0.25)


def test_adaptive_update_on_a_constant_regressor_integrates_linearly():
    ups = (2.0, 3.0, 4.0, 5.0)
    law = make(Upsilon=ups, Gamma2=(0.0, 0.0), K1=(0.0, 0.0), K2=(0.0, 0.0))
    est = np.array([[0.0, 0.0], [0.5, -0.5], [1.5, 2.0]])  # q̂, q̂̇, q̂̈
    des = np.array([[0.0, 0.0], [0.7, -0.2], [0.0, 0.0]])
    r = des[1] - est[1]  # r_h = ė when e = 0 and Γ2 = 0 (eq 14)
    phis = []
    for k in range(100):
        law.update(k, est, des)
        phis.append(law.phi.copy())
    phis = np.array(phis)
    slope = DT * np.concatenate([np.array(ups[:2]) * est[2] * r, np.array(ups[2:]) * np.sign(est[1]) * r])
    np.testing.assert_allclose(phis, np.outer(np.arange(1, 101), slope), rtol=1e-12)  # eq (24)


def test_no_afb_never_reads_an_acceleration():
    law = make(afb=False, Upsilon=(20, 20, 20, 20))
    est = np.array([[0.01, -0.02], [0.1, 0.2], [np.nan, np.nan]])
    des = np.array([[0.02, 0.0], [0.3, 0.1], [np.nan, np.nan]])
    for k in range(10):
        out = law.update(k, est, des)
        assert np.all(np.isfinite(out)) and np.all(np.isfinite(law.Fs_hat))
    assert np.all(law.phi[:2] == 0) and np.all(np.isnan(law.J_hat))
    afb = make(afb=True)
    assert np.all(np.isnan(afb.update(0, est, des)[2]))  # the AFB law does read it


def test_torque_law_eq_21_on_one_tick():
    cfg = dict(Gamma1=(2.0, 3.0), Gamma2=(5.0, 7.0), Lambda=(11.0, 13.0), K1=(0.5, 0.25), K2=(0.1, 0.2),
               kappa=100.0, delta0=0.1, delta1=0.2, phi0=(1.0, 2.0, 0.3, 0.4))
    law = make(**cfg)
    est = np.array([[0.1, -0.2], [0.3, 0.4], [1.0, -2.0]])
    des = np.array([[0.15, -0.1], [0.2, 0.5], [0.5, -1.0]])
    out = law.update(0, est, des)
    e, ed, edd = des - est
    ie = e * DT
    r = ed + np.array(cfg["Gamma1"]) * e + np.array(cfg["Gamma2"]) * ie
    z = np.sqrt(np.sum(e**2) + np.sum(r**2) + np.sum(edd**2))
    delta = 0.1 + 0.2 * z
    theta = np.array(cfg["K1"]) * r + np.array(cfg["K2"]) * edd
    tau_a = np.array([1.0, 2.0]) * est[2] + np.array([0.3, 0.4]) * np.sign(est[1])
    tau = np.array(cfg["Lambda"]) * r + 100.0 * delta**2 * r + theta + tau_a
    np.testing.assert_allclose(out[2], tau, rtol=1e-13)


def test_saturation_and_anti_windup():
    law = make(tau_max=(1.0, 1.0), Lambda=(100.0, 100.0))
    est, des = np.zeros((3, 2)), np.zeros((3, 2))
    des[0] = 0.5  # large error pushes into the limit
    for k in range(50):
        out = law.update(k, est, des)
    assert np.all(out[2] == 1.0)
    assert np.all(law.int_e == 0.0)  # not integrated while saturated in the error's direction
    assert np.all(law.phi == 0.0)
    free = make(tau_max=(1.0, 1.0), Lambda=(100.0, 100.0), anti_windup=False)
    for k in range(50):
        free.update(k, est, des)
    np.testing.assert_allclose(free.int_e, 50 * 0.5 * DT)


@pytest.mark.parametrize(
    "kw, needle",
    [
        (dict(Lambda=(-1.0, 1.0)), "controller.Lambda: must be positive"),
        (dict(Gamma1=(1.0, 2.0, 3.0)), "controller.Gamma1: must have 2 entries"),
        (dict(K1=((1.0, 0.5), (0.0, 1.0))), "controller.K1: must be diagonal"),
        (dict(K2=(float("nan"), 0.0)), "controller.K2: must be finite"),
        (dict(regressor="guessed"), "controller.regressor"),
        (dict(kappa=-1.0), "controller.kappa"),
    ],
)
def test_bad_gains(kw, needle):
    with pytest.raises(UserError, match=needle.replace(".", r"\.")):
        make(**kw)


def test_bad_period():
    with pytest.raises(UserError, match="controller.period"):
        make(period=0.0)


def test_gain_check_33():
    chk = gain_check(LawConfig())
    # K2 = 0.01 → K2'K2/2 = 5e-5 > 1/(4·1e4) = 2.5e-5
    assert chk.terms["K2'K2/2"][1] == pytest.approx(5e-5)
    assert chk.bound == pytest.approx(2.5e-5) and chk.passed
    assert not gain_check(LawConfig(kappa=1e3)).passed
    assert not gain_check(LawConfig(afb=False)).passed  # K2 = 0: (33) cannot hold without AFB
    mixed = gain_check(LawConfig(K2=(0.01, 0.005), kappa=1e4))
    assert mixed.passed_as_printed and not mixed.passed  # 2-norm vs smallest eigenvalue
