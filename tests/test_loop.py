"""The mjcb_control adapter: clocking, callback hygiene, divergence, interrupts."""

import mujoco
import numpy as np
import pytest

from pantilt_mj.errors import UserError
from pantilt_mj.sim.loop import Action, installed_control
from pantilt_mj.runner import build_loop
from pantilt_mj.scenario.schema import Scenario, Simulation


ENGINES = pytest.mark.parametrize("engine", ["compiled", "python"])


def sc(**sim):
    s = Scenario(simulation=Simulation(**sim))
    s.name = "t"
    return s


def sentinel(m, d):
    pass


def test_extra_forward_calls_do_not_advance_the_controller():
    loop = build_loop(sc(), "afb", duration=0.05)
    loop.reset()
    m, d = loop.model, loop.data
    with installed_control(loop._callback):
        for _ in range(5):
            mujoco.mj_forward(m, d)  # a viewer's redraw, say
        assert loop._k == 1
        mujoco.mj_step(m, d, 2 * loop.steps_per_tick)
        assert loop._k == 2  # the tick at t = 0 did not run twice; one new tick per control period
        for _ in range(3):
            mujoco.mj_forward(m, d)
        assert loop._k == 3  # t = 2 dt reached: exactly one more


@ENGINES
def test_ticks_at_the_control_rate_and_torque_held(engine):
    loop = build_loop(sc(engine=engine), "afb", duration=0.5)
    res = loop.run()
    assert res.status == "completed" and loop.record.size == 500
    np.testing.assert_allclose(np.diff(loop.record.t), 1e-3, rtol=1e-12)


@ENGINES
def test_callback_restored_after_a_run_that_raised(engine):
    def boom(loop, k):
        raise RuntimeError("boom")

    loop = build_loop(sc(engine=engine), "afb", duration=0.2)
    loop.actions = [Action(tick=50, apply=boom)]
    loop.__post_init__()
    mujoco.set_mjcb_control(sentinel)
    try:
        with pytest.raises(RuntimeError, match="boom"):
            loop.run()
        assert mujoco.get_mjcb_control() is sentinel
    finally:
        mujoco.set_mjcb_control(None)


@ENGINES
def test_interrupt_keeps_the_partial_record(engine):
    def ctrl_c(loop, k):
        raise KeyboardInterrupt

    loop = build_loop(sc(engine=engine), "no_afb", duration=0.5)
    loop.actions = [Action(tick=123, apply=ctrl_c)]
    loop.__post_init__()
    with pytest.raises(KeyboardInterrupt):
        loop.run()
    assert loop.result.status == "interrupted"
    assert loop.record.size == 123 and np.all(np.isfinite(loop.record["tau"]))
    assert mujoco.get_mjcb_control() is None


@ENGINES
def test_divergence_stops_early_and_keeps_the_record(engine):
    s = sc(engine=engine)
    s.controller.Lambda = [4.0e5, 4.0e5]  # far too stiff for a 1 kHz loop
    loop = build_loop(s, "afb", duration=5.0)
    res = loop.run()
    assert res.status == "diverged" and res.reason
    assert 0 < loop.record.size < 5000 and res.t_end == loop.record.t[-1]


def test_control_rate_must_divide_the_physics_rate():
    with pytest.raises(UserError, match="simulation.control_rate: 3000 Hz is not an integer divisor"):
        build_loop(sc(control_rate=3000.0), "afb", duration=0.1)


@ENGINES
def test_same_seed_same_record_bit_for_bit(engine):
    a = build_loop(sc(engine=engine), "afb", duration=1.0)
    a.run()
    b = build_loop(sc(engine=engine), "afb", duration=1.0)
    b.run()
    np.testing.assert_array_equal(a.record.data, b.record.data)


@pytest.mark.parametrize("d", [0, 1, 3])
def test_compute_delay_shifts_the_applied_torque_by_d_ticks_exactly(d):
    loop = build_loop(sc(duration=0.3, compute_delay_ticks=d), "afb")
    assert loop.run().status == "completed"
    rec = loop.record
    # replay the law on what it saw: its commands, tick by tick
    loop.law.reset()
    cmd = np.array([loop.law.update(k, np.stack([rec["q_hat"][k], rec["qd_hat"][k], rec["qdd_hat"][k]]),
                                    np.stack([rec["q_des"][k], rec["qd_des"][k], rec["qdd_des"][k]]))[2].copy()
                    for k in range(rec.size)])
    np.testing.assert_array_equal(rec["tau"][d:], cmd[: rec.size - d])
    np.testing.assert_array_equal(rec["tau"][:d], 0.0)


def test_new_options_at_their_defaults_change_nothing_bit_for_bit():
    from pantilt_mj.scenario.schema import Controller

    base = sc(duration=0.5)
    explicit = sc(duration=0.5)
    explicit.controller = Controller(acc_in_delta=True, adaptation_regressor="measured", q_filter_hz=0.0,
                                     memory_leak=0.0, phi_min=[-1e9] * 4, phi_max=[1e9] * 4)
    for v in ("afb", "no_afb"):
        a, b = build_loop(base, v), build_loop(explicit, v)
        a.run(), b.run()
        np.testing.assert_array_equal(a.record.data[: a.record.size], b.record.data[: b.record.size])
