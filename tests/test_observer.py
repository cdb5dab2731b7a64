"""Cascaded HGO of eq (1)-(4), single HGO, finite-difference baselines."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pantilt_mj.errors import UserError
from pantilt_mj.sensing.observer import (
    BackwardDifference,
    CascadedHGO,
    FilteredDifference,
    HighGainObserver,
    ObserverConfig,
    _check_discrete,
    chgo_step,
)

DT = 1e-3


def _gains(c: ObserverConfig) -> tuple[float, float, float, float]:
    """L1..L4 of eq (2) and (4), written out independently of the module."""
    return c.beta1 / c.eps1, c.beta2 / c.eps1**2, c.beta3 / c.eps2, c.beta4 / c.eps2**2


def _continuous_response(c: ObserverConfig, w: float) -> tuple[complex, complex, complex]:
    """Transfer functions y1 → (x̂o1, ẑo1, ẑo2) of eq (1)-(4) at s = jω.

    From eq (1): X1 = (L1 s + L2)/(s² + L1 s + L2) Y1 and X2 = L2 s/(s² + L1 s + L2) Y1;
    eq (3) applies the same forms with L3, L4 to Y2 = X2.
    """
    L1, L2, L3, L4 = _gains(c)
    s = 1j * w
    d1 = s**2 + L1 * s + L2
    d2 = s**2 + L3 * s + L4
    hv1 = L2 * s / d1
    return (L1 * s + L2) / d1, hv1 * (L3 * s + L4) / d2, hv1 * L4 * s / d2


def _run(obs, y: np.ndarray) -> np.ndarray:
    out = np.empty((y.shape[0], 3, y.shape[1]))
    for k in range(y.shape[0]):
        out[k] = obs.update(y[k])
    return out


def test_default_gains_are_hurwitz_and_several_samples_slow() -> None:
    c = ObserverConfig()
    assert (c.beta1, c.beta2, c.beta3, c.beta4) == (math.sqrt(2), 1.0, math.sqrt(2), 1.0)
    assert c.eps1 >= 3 * DT and c.eps2 >= 3 * DT
    obs = CascadedHGO(c, 2, DT)
    assert obs.Ad.shape == (2, 4, 4) and obs.Bd.shape == (2, 4) and obs.x.shape == (2, 4)
    assert np.all(np.linalg.eigvals(obs.A[0]).real < 0)
    assert max(abs(np.linalg.eigvals(obs.Ad[0]))) < 1


def test_dc_gain_is_one() -> None:
    """Constant input: position → the input, velocity and acceleration → 0.

    Exactly, the fixed point (I − Ad)⁻¹ Bd of the discrete system is [1, 0, 0, 0];
    in simulation, 2 s is > 90 time constants of the slowest pole (√2 ε2).
    """
    obs = CascadedHGO(ObserverConfig(), 2, DT)
    fixed = np.linalg.solve(np.eye(4) - obs.Ad[0], obs.Bd[0])
    assert np.allclose(fixed, [1, 0, 0, 0], atol=1e-9)
    obs.reset(np.zeros(2))
    y = np.array([0.7, -1.2])
    for _ in range(2000):
        out = obs.update(y)
    assert np.allclose(out[0], y, atol=1e-10)
    assert np.allclose(out[1:], 0.0, atol=1e-8)


def test_reset_at_first_reading_does_not_peak() -> None:
    obs = CascadedHGO(ObserverConfig(), 2, DT)
    y0 = np.array([1.3, -0.4])
    obs.reset(y0)
    assert np.array_equal(obs.out[0], y0) and np.all(obs.out[1:] == 0)
    peak = np.max(np.abs(_run(obs, np.tile(y0, (100, 1)))[:, 1:]))
    assert peak < 1e-9


@pytest.mark.parametrize("w", [2.0, 5.0])
def test_sinusoid_inside_bandwidth_matches_transfer_function(w: float) -> None:
    """y1 = A sin(ωt), ω ≪ 1/ε2 ≈ 67 rad/s, no quantization.

    Derivation of the bound: in steady state the error of the k-th derivative
    estimate (k = 1 velocity ẑo1, k = 2 acceleration ẑo2) is a sinusoid of
    amplitude A·|H(jω) − (jω)^k| with H the continuous transfer function of
    eq (1)-(4) (``_continuous_response``). Sampling adds the discretisation
    allowance: the ZOH delays the input by dt/2 and ``update`` returns the state
    one dt later, a net advance of dt/2, i.e. a factor e^{jωdt/2} on H, which
    moves it by at most |H|·ωdt/2 (+1 % for the O((ω dt)²) rest). The start-up
    transient is gone after 1 s (> 40 time constants). The measured amplitude
    must also agree with that derivation's estimate to 1 %, so the
    test fails if the error is too small as well (e.g. a wrong derivative row).
    """
    c = ObserverConfig()
    A = 0.5
    t = np.arange(int(round((1.0 + 2 * 2 * math.pi / w) / DT))) * DT
    y = A * np.sin(w * t)
    obs = CascadedHGO(c, 1, DT)
    obs.reset(y[:1])
    est = _run(obs, y[:, None])[:, :, 0]
    ss = t >= 1.0
    _, hv, ha = _continuous_response(c, w)
    for row, h, k, truth in ((1, hv, 1, A * w * np.cos(w * t)), (2, ha, 2, -A * w**2 * np.sin(w * t))):
        err = np.max(np.abs(est[ss, row] - truth[ss]))
        cont = A * abs(h - (1j * w) ** k)
        allowance = A * abs(h) * (w * DT / 2) * 1.01
        assert err <= cont + allowance, (k, err, cont, allowance)
        predicted = A * abs(h * np.exp(1j * w * DT / 2) - (1j * w) ** k)
        assert err == pytest.approx(predicted, rel=0.01), (k, err, predicted)


def _eq1_4_rhs(c: ObserverConfig, u: float):
    """Right-hand side of eq (1)-(4) written out literally, y1 = u held."""
    L1, L2, L3, L4 = _gains(c)

    def f(_t: float, s: np.ndarray) -> list[float]:
        x1, x2, z1, z2 = s
        return [x2 + L1 * (u - x1), L2 * (u - x1), z2 + L3 * (x2 - z1), L4 * (x2 - z1)]

    return f


def test_discrete_observer_equals_fine_continuous_integration() -> None:
    """Exact ZOH discretisation vs DOP853 (rtol 1e-11) of eq (1)-(4), input held per tick."""
    c = ObserverConfig(eps1=0.004, eps2=0.01)
    k = 150
    t = np.arange(k) * DT
    y = 0.8 * np.sin(3 * t) + 0.05 * np.sin(40 * t) + 0.01 * (np.arange(k) % 7 == 0)  # with kicks
    obs = CascadedHGO(c, 1, DT)
    obs.reset(y[:1])
    got = _run(obs, y[:, None])[:, :, 0]
    s = np.array([y[0], 0.0, 0.0, 0.0])
    ref = np.empty((k, 3))
    for i in range(k):
        sol = solve_ivp(_eq1_4_rhs(c, y[i]), (0.0, DT), s, method="DOP853", rtol=1e-11, atol=1e-12)
        s = sol.y[:, -1]
        ref[i] = s[0], s[2], s[3]
    scale = np.max(np.abs(ref), axis=0)
    assert np.all(np.abs(got - ref) <= 1e-10 * scale + 1e-12), np.max(np.abs(got - ref) / scale, axis=0)


def test_kernel_direct_call_and_per_joint_gains() -> None:
    cfg = ObserverConfig(eps1=(0.005, 0.01), eps2=(0.015, 0.02))
    both = CascadedHGO(cfg, 2, DT)
    assert not np.allclose(both.Ad[0], both.Ad[1])
    single = CascadedHGO(ObserverConfig(eps1=0.01, eps2=0.02), 1, DT)
    assert np.allclose(both.Ad[1], single.Ad[0]) and np.allclose(both.Bd[1], single.Bd[0])
    x, out = np.zeros((2, 4)), np.zeros((3, 2))
    y = np.array([0.1, 0.2])
    chgo_step(both.Ad, both.Bd, x, y, out)
    both.reset(np.zeros(2))
    assert np.array_equal(both.update(y), out)
    with pytest.raises(UserError, match=r"observer.eps1: expected one value or 3"):
        CascadedHGO(cfg, 3, DT)


def test_single_hgo_velocity_and_no_acceleration() -> None:
    """Eq (1)-(2) alone: x̂o2 = L2 s/(s² + L1 s + L2) y1; same bound as above at ω = 3 rad/s."""
    c = ObserverConfig()
    w, A = 3.0, 0.5
    t = np.arange(4000) * DT
    obs = HighGainObserver(c, 1, DT)
    obs.reset(np.zeros(1))
    est = _run(obs, (A * np.sin(w * t))[:, None])[:, :, 0]
    L1, L2, _, _ = _gains(c)
    s = 1j * w
    h = L2 * s / (s**2 + L1 * s + L2)
    err = np.max(np.abs(est[1000:, 1] - A * w * np.cos(w * t[1000:])))
    assert err <= A * (abs(h - s) + abs(h) * w * DT / 2 * 1.01)
    assert np.all(np.isnan(est[:, 2]))


def test_backward_and_double_difference_known_answers() -> None:
    """y = t² sampled: (y_k − y_{k−1})/dt = (2k − 1) dt, double difference = 2 exactly."""
    bd = BackwardDifference(1, DT)
    t = np.arange(10) * DT
    bd.reset(np.zeros(1))
    est = _run(bd, (t**2)[:, None])[:, :, 0]
    assert np.allclose(est[1:, 1], (2 * np.arange(1, 10) - 1) * DT, rtol=1e-9, atol=0)
    assert np.allclose(est[2:, 2], 2.0, rtol=1e-6)
    assert np.array_equal(est[:, 0], t**2)


def test_filtered_difference_on_a_ramp() -> None:
    """Ramp y = c t: velocity → c (geometric, factor 1 − α per tick), acceleration → 0."""
    fd = FilteredDifference(1, DT, tau=0.01)
    assert fd.alpha == pytest.approx(1 - math.exp(-0.1))
    fd.reset(np.zeros(1))
    est = _run(fd, (0.5 * np.arange(1, 1001) * DT)[:, None])[:, :, 0]
    assert est[-1, 1] == pytest.approx(0.5, rel=1e-12)
    assert abs(est[-1, 2]) < 1e-9
    assert est[0, 1] == pytest.approx(0.5 * fd.alpha)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"eps1": 0.0}, "observer.eps1"),
        ({"eps2": -0.1}, "observer.eps2"),
        ({"beta1": -1.0}, "observer.beta1"),
        ({"beta2": 0.0}, "observer.beta2"),
        ({"beta3": -2.0}, "observer.beta3"),
        ({"beta4": -1.0}, "observer.beta4"),
        ({"beta1": float("nan")}, "observer.beta1"),
        ({"eps2": float("nan")}, "observer.eps2"),
        ({"eps1": (0.005, float("nan"))}, "observer.eps1"),
        ({"eps1": "fast"}, "observer.eps1"),
        ({"beta2": float("inf")}, "observer.beta2"),
    ],
)
def test_bad_gains_are_one_line_user_errors(kwargs: dict, field: str) -> None:
    with pytest.raises(UserError) as info:
        ObserverConfig(**kwargs)
    msg = str(info.value)
    assert msg.startswith(field + ": ") and "\n" not in msg
    if field.startswith("observer.beta") and "nan" not in msg and "inf" not in msg:
        assert "Hurwitz" in msg


@pytest.mark.parametrize("dt", [0.0, -1e-3, float("nan"), float("inf")])
def test_bad_dt(dt: float) -> None:
    for cls in (CascadedHGO, HighGainObserver):
        with pytest.raises(UserError, match=r"^dt: must be finite and positive"):
            cls(ObserverConfig(), 2, dt)
    with pytest.raises(UserError, match=r"^dt: "):
        BackwardDifference(2, dt)


def test_bad_filter_tau_and_unstable_discrete_system() -> None:
    with pytest.raises(UserError, match=r"^filter.tau: must be finite and positive"):
        FilteredDifference(2, DT, tau=0.0)
    with pytest.raises(UserError, match=r"spectral radius 1\.1 >= 1"):
        _check_discrete(np.array([[[1.1, 0.0], [0.0, 0.5]]]), "test", DT)
    with pytest.raises(UserError, match=r"not finite"):
        _check_discrete(np.array([[[np.nan, 0.0], [0.0, 0.5]]]), "test", DT)
