"""The hybrid law's parts against known answers (eq 14, 21-25, 33)."""

import numpy as np
import pytest

from pantilt_mj.errors import UserError
from pantilt_mj.control.hybrid import HybridLaw, LawConfig, gain_check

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
        th.append(law.sig[0].copy())  # the signal theta_hat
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
        law.update(k, est, des)
        th.append(law.sig[0].copy())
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


# -- ablation switches and learning-memory options (docs/afb.md) ------------------------------------------

def one_tick(k=0, **kw):
    law = make(**kw)
    est = np.array([[0.1, -0.2], [0.3, 0.4], [1.0, -2.0]])
    des = np.array([[0.15, -0.1], [0.2, 0.5], [0.5, -1.0]])
    return law, law.update(k, est, des).copy(), est, des


def test_acc_in_delta_off_changes_delta_only_and_only_with_afb():
    cfg = dict(kappa=100.0, delta0=0.1, delta1=0.2, K2=(0.1, 0.2))
    law_on, on, est, des = one_tick(**cfg)
    law_off, off, _, _ = one_tick(acc_in_delta=False, **cfg)
    e, ed, edd = des - est
    r = on[1]
    z_off = np.sqrt(np.sum(e**2) + np.sum(r**2))
    z_on = np.sqrt(z_off**2 + np.sum(edd**2))
    # τ differs by exactly κ(δ_on² − δ_off²) r: the robust term alone; e, r_h, ϑ̂ are untouched
    np.testing.assert_allclose(on[2] - off[2], 100.0 * ((0.1 + 0.2 * z_on) ** 2 - (0.1 + 0.2 * z_off) ** 2) * r,
                               rtol=1e-12)
    np.testing.assert_array_equal(on[[0, 1]], off[[0, 1]])
    np.testing.assert_array_equal(law_on.sig[0], law_off.sig[0])  # ϑ̂
    # without AFB there is no ë in Z to drop
    _, a, _, _ = one_tick(afb=False, **cfg)
    _, b, _, _ = one_tick(afb=False, acc_in_delta=False, **cfg)
    np.testing.assert_array_equal(a, b)


def test_adaptation_regressor_separates_feedforward_and_adaptation():
    ups = (2.0, 3.0, 4.0, 5.0)
    phi0 = (1.0, 2.0, 0.3, 0.4)
    est = np.array([[0.0, 0.0], [0.5, -0.5], [1.5, 2.0]])
    des = np.array([[0.0, 0.0], [-0.7, 0.2], [0.25, -0.5]])
    r = des[1] - est[1]
    law = make(Upsilon=ups, phi0=phi0, Gamma2=(0.0, 0.0), K1=(0.0, 0.0), K2=(0.0, 0.0), adaptation_regressor="desired")
    out = law.update(0, est, des).copy()
    # feedforward from the estimates (regressor = measured) ...
    lam = np.array(LawConfig().Lambda)
    tau_a = out[3] - lam * r - 1e4 * (0.01 + 0.01 * np.sqrt(np.sum(r**2) + np.sum((des[2] - est[2]) ** 2))) ** 2 * r
    np.testing.assert_allclose(tau_a, np.array(phi0[:2]) * est[2] + np.array(phi0[2:]) * np.sign(est[1]), rtol=1e-12)
    # ... adaptation from q̇_d, q̈_d
    step = DT * np.concatenate([np.array(ups[:2]) * des[2] * r, np.array(ups[2:]) * np.sign(des[1]) * r])
    np.testing.assert_allclose(law.phi - np.array(phi0), step, rtol=1e-12)
    # the reverse split
    rev = make(Upsilon=ups, phi0=phi0, Gamma2=(0.0, 0.0), K1=(0.0, 0.0), K2=(0.0, 0.0), regressor="desired",
               adaptation_regressor="measured")
    rev.update(0, est, des)
    step = DT * np.concatenate([np.array(ups[:2]) * est[2] * r, np.array(ups[2:]) * np.sign(est[1]) * r])
    np.testing.assert_allclose(rev.phi - np.array(phi0), step, rtol=1e-12)


def test_no_afb_feedforward_uses_desired_acceleration_and_never_reads_the_estimate():
    phi0 = (1.0, 2.0, 0.3, 0.4)
    est = np.array([[0.01, -0.02], [0.1, -0.2], [np.nan, np.nan]])
    des = np.array([[0.02, 0.0], [0.3, 0.1], [0.5, -1.5]])
    ff = make(afb=False, no_afb_feedforward=True, phi0=phi0, K1=(0.0, 0.0))
    plain = make(afb=False, phi0=phi0, K1=(0.0, 0.0))
    a = ff.update(0, est, des).copy()
    b = plain.update(0, est, des).copy()
    assert np.all(np.isfinite(a)) and np.all(np.isfinite(ff.phi))
    np.testing.assert_allclose(a[2] - b[2], np.array(phi0[:2]) * des[2], rtol=1e-12)  # + Ĵ q̈_d, sgn from q̂̇
    r = a[1]
    np.testing.assert_allclose(ff.J_hat - phi0[:2], DT * 20.0 * des[2] * r, rtol=1e-12)  # Ĵ adapts on q̈_d
    assert np.all(np.isnan(plain.J_hat))
    with pytest.raises(UserError, match="controller.no_afb_feedforward"):
        make(afb=True, no_afb_feedforward=True)


def test_q_filter_of_a_constant_memory_is_identity():
    N = 200
    law = make(period=N * DT, q_filter_hz=50.0, K1=(0.0, 0.0), K2=(0.0, 0.0), Upsilon=(0, 0, 0, 0))
    assert law.scal.shape[0] > 15 and law.mem.shape[0] > N + 2
    law.mem[:] = np.array([0.7, -0.3])
    zero = np.zeros((3, 2))
    for k in range(10 * N, 10 * N + 3 * N):
        law.update(k, zero, zero)
        th = law.sig[0]
        np.testing.assert_allclose(th, [0.7, -0.3], rtol=1e-12)


def test_q_filter_is_zero_phase_and_low_pass():
    from pantilt_mj.control.hybrid import q_filter_taps

    fs, fc, ticks = 1000.0, 5.0, 1000.4
    taps, first = q_filter_taps(fc, 1 / fs, ticks)
    ages = first + np.arange(len(taps))
    assert first >= 1 and np.sum(taps) == pytest.approx(1.0, abs=1e-12)
    assert np.sum(taps * ages) == pytest.approx(ticks, abs=1e-9)  # centred on T/dt: no delay, no phase
    for f, lo, hi in ((0.5, 0.99, 1.01), (fc, 0.4, 0.6), (3 * fc, -0.01, 0.01)):
        h = np.sum(taps * np.exp(-2j * np.pi * f / fs * (ages - ticks)))
        assert lo <= abs(h) <= hi and abs(h.imag) < 1e-5  # linear interpolation of the 0.4 tick: ~1e-7 phase


def test_memory_leak_shrinks_the_memory_by_its_factor_each_period():
    N = 10
    law = make(period=N * DT, memory_leak=0.25, K1=(0.0, 0.0), K2=(0.0, 0.0), Upsilon=(0, 0, 0, 0))
    law.mem[:] = 1.0
    zero = np.zeros((3, 2))
    th = []
    for k in range(10 * N, 13 * N):
        law.update(k, zero, zero)
        th.append(law.sig[0, 0])
    np.testing.assert_allclose(th[0::N], [0.75, 0.75**2, 0.75**3], rtol=1e-14)


def test_projection_clamps_phi_into_its_bounds():
    law = make(Upsilon=(1e4, 1e4, 1e4, 1e4), phi_min=(-1.0, -1.0, 0.0, 0.0), phi_max=(0.5, 2.0, 0.25, 3.0))
    est = np.array([[0.0, 0.0], [0.5, 0.5], [1.0, 1.0]])
    des = np.array([[0.1, 0.1], [1.0, 1.0], [0.0, 0.0]])
    for k in range(200):
        law.update(k, est, des)
    np.testing.assert_array_equal(law.phi, [0.5, 2.0, 0.25, 3.0])
    with pytest.raises(UserError, match="controller.phi0"):
        make(phi_min=(0.5, 0.0, 0.0, 0.0))
    with pytest.raises(UserError, match="controller.phi_min"):
        make(phi_min=(1.0, 0.0, 0.0, 0.0), phi_max=(0.0, 1.0, 1.0, 1.0))


@pytest.mark.parametrize("kw, needle", [
    (dict(q_filter_hz=0.1), "controller.q_filter_hz: the filter"),
    (dict(q_filter_hz=600.0), "controller.q_filter_hz: must be below the Nyquist"),
    (dict(memory_leak=1.0), "controller.memory_leak"),
    (dict(adaptation_regressor="guessed"), "controller.adaptation_regressor"),
])
def test_bad_memory_options(kw, needle):
    with pytest.raises(UserError, match=needle.replace(".", r"\.")):
        make(period=6.0, **kw)
