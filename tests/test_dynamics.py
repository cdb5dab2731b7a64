"""The analytic model of eq (5)-(6) against MuJoCo, and the MJCF's structure recovered independently."""

import mujoco
import numpy as np
import pytest

from pantilt_mj.plant import dynamics as dy
from pantilt_mj.plant.model import load_model, read_params
from pantilt_mj.trajectory import PaperTrajectory


@pytest.fixture(scope="module")
def model():
    return load_model()


def _mj(model, q, qd):
    d = mujoco.MjData(model)
    d.qpos[:], d.qvel[:] = q, qd
    mujoco.mj_forward(model, d)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, d, M)  # mujoco 4 signature
    return M, d.qfrc_bias.copy()


@pytest.mark.parametrize("overrides", [{}, {"m1": 20.0, "m2": 2.0, "l1": 0.5, "l2": 0.3, "J": [1.0, 0.5]}])
def test_analytic_matches_mujoco(overrides):
    m = load_model(overrides=overrides)
    p = read_params(m)
    rng = np.random.default_rng(1)
    for _ in range(60):
        q, qd = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3, 3, 2)
        M, bias = _mj(m, q, qd)
        Ma = dy.inertia(p, q)
        np.testing.assert_allclose(Ma, M, rtol=1e-9, atol=1e-12 * np.abs(M).max())
        np.testing.assert_allclose(dy.bias(p, q, qd), bias, rtol=1e-9, atol=1e-9 * max(1.0, np.abs(bias).max()))


def test_read_params_round_trip(model):
    assert read_params(model) == dy.PlantParams()
    m = load_model(overrides={"Fs": {"tilt": 0.7}, "Fv": [0.5, 0.1], "torque_limit": [30, 8]})
    p = read_params(m)
    assert p.Fs == (3.1, 0.7) and p.Fv == (0.5, 0.1)
    assert list(np.abs(m.actuator_ctrlrange[:, 1])) == [30, 8]


def test_structure_recovered_from_mujoco_alone(model):
    """Fit D11 = a + b cos q2 + c cos² q2, G2 = g2 cos q2 from MuJoCo's own numbers; recover m2, l1, l2."""
    q2 = np.linspace(-1.5, 1.5, 31)
    D11, D12, D22, G = [], [], [], []
    for x in q2:
        M, bias = _mj(model, [0.3, x], [0.0, 0.0])
        D11.append(M[0, 0] - model.dof_armature[0])
        D12.append(M[0, 1])
        D22.append(M[1, 1] - model.dof_armature[1])
        G.append(bias)
    D11, D22, G = np.array(D11), np.array(D22), np.array(G)
    assert np.max(np.abs(D12)) < 1e-15  # D12 = 0 up to rounding
    assert np.ptp(D22) < 1e-14  # constant D22
    A = np.stack([np.ones_like(q2), np.cos(q2), np.cos(q2) ** 2], axis=1)
    (a, b, c), res, *_ = np.linalg.lstsq(A, D11, rcond=None)
    assert np.max(np.abs(A @ [a, b, c] - D11)) < 1e-12
    ia = model.body_inertia[model.body("tilt_link").id][0]  # the rod's own-axis inertia
    assert c == pytest.approx(D22[0] - ia, abs=1e-12)  # c = D22 up to the tiny rod inertia
    assert np.all(np.abs(G[:, 0]) < 1e-12)  # G1 = 0
    g2 = np.linalg.lstsq(np.cos(q2)[:, None], G[:, 1], rcond=None)[0][0]
    assert np.max(np.abs(g2 * np.cos(q2) - G[:, 1])) < 1e-12  # G2 ∝ cos q2
    g = -model.opt.gravity[2]
    m2l2 = 2 * g2 / g  # G2 = ½ m2 g l2 cos q2
    l2 = 3 * D22[0] / m2l2  # D22 = ⅓ m2 l2²
    m2 = m2l2 / l2
    l1 = b / (m2 * l2)  # b = m2 l1 l2
    assert (m2, l1, l2) == pytest.approx((0.62, 0.3, 0.6), rel=1e-9)
    # the constant term is the physical reading ½ m1 l1² + m2 l1² (docs/paper-readings.md, eq 6), not m2 l2²
    assert a == pytest.approx(0.5 * 43.5 * 0.3**2 + m2 * l1**2 + ia, rel=1e-12)
    # Coriolis terms of eq (6): h = C q̇ at a state with both velocities
    q, qd = np.array([0.2, 0.7]), np.array([1.3, -0.4])
    _, bias = _mj(model, q, qd)
    h = bias - dy.gravity(read_params(model), q)
    C11 = -b * qd[1] * np.sin(q[1])
    C12 = -c * qd[0] * np.sin(2 * q[1])
    C21 = qd[0] * (0.5 * b * np.sin(q[1]) + 0.5 * c * np.sin(2 * q[1]))
    np.testing.assert_allclose(h, [C11 * qd[0] + C12 * qd[1], C21 * qd[0]], rtol=1e-10)


def test_regressor_reproduces_property_4():
    rng = np.random.default_rng(2)
    qd, qdd = rng.normal(size=(5, 2)), rng.normal(size=(5, 2))
    p = dy.PlantParams()
    W = dy.regressor(qd, qdd)
    assert W.shape == (5, 2, 4)
    np.testing.assert_allclose(W @ p.Phi, np.asarray(p.J) * qdd + np.asarray(p.Fs) * np.sign(qd))
    assert dy.regressor(qd, None).shape == (5, 2, 2)


def test_theta_and_alpha():
    p, tr = dy.PlantParams(), PaperTrajectory()
    t = 4 * tr.period + np.linspace(0, tr.period, 4096, endpoint=False)
    s = tr.sample(t)
    th = dy.theta(p, s.q, s.qd, s.qdd)
    # eq (16) plus the J and Fs terms is the whole inverse dynamics of eq (5)
    full = th + np.asarray(p.J) * s.qdd + np.asarray(p.Fs) * np.sign(s.qd)
    np.testing.assert_allclose(full, dy.inverse_dynamics(p, s.q, s.qd, s.qdd), rtol=1e-12, atol=1e-12)
    a = dy.alpha_bounds(p, tr, margin=1.0)
    np.testing.assert_allclose(a, np.abs(th).max(axis=0))
    assert np.all(dy.alpha_bounds(p, tr, include_motor_inertia=True) > dy.alpha_bounds(p, tr))
    with pytest.raises(ValueError, match="margin"):
        dy.alpha_bounds(p, tr, margin=0.5)


def test_default_plant_needs_the_papers_rms_torque():
    """The free parameters were chosen so eq (42) needs ≈ 7.5 and 2.0 N·m RMS (models/README.md)."""
    p, tr = dy.PlantParams(), PaperTrajectory()
    t = 4 * tr.period + np.linspace(0, tr.period, 20000, endpoint=False)
    s = tr.sample(t)
    rms = np.sqrt(np.mean(dy.inverse_dynamics(p, s.q, s.qd, s.qdd) ** 2, axis=0))
    np.testing.assert_allclose(rms, [7.5, 2.0], rtol=0.01)


def test_params_validation():
    with pytest.raises(ValueError, match="m1"):
        dy.PlantParams(m1=-1.0)
    with pytest.raises(ValueError, match="Fs"):
        dy.PlantParams(Fs=(float("nan"), 0.4))
