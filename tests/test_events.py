"""Scenario events: compilation into actions and the disturbance array, and their effect on a run."""

import ast
import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from pantilt_mj.sensing.encoder import ENC_NOISE
from pantilt_mj.sim import events as events_module
from pantilt_mj.sim.events import DRIFT_UPDATE_S, event_records, event_spans
from pantilt_mj.sim.loop import Action
from pantilt_mj.runner import build_loop, run_variant
from pantilt_mj.scenario.schema import Scenario

TWO_PI = 2.0 * math.pi


ENGINES = pytest.mark.parametrize("engine", ["compiled", "python"])


def _dist(loop):
    """The disturbance torque of the whole run, (ticks, n)."""
    return loop.disturbance(0, loop.ticks)


def scenario(events, duration=1.0, engine="compiled", **sections):
    sc = Scenario(simulation={"duration": duration, "engine": engine}, events=events, **sections)
    sc.name = "t"
    return sc


def probe(loop, fn):
    """Run ``loop`` with ``fn(loop, k)`` called at every tick, after that tick's events; returns the values."""
    seen = []
    loop.actions = [*loop.actions, *(Action(tick=k, apply=lambda lp, k: seen.append(fn(lp, k)))
                                     for k in range(loop.ticks))]
    loop.__post_init__()
    loop.run()
    return np.array(seen)


def test_step_applies_at_its_tick_and_restores_the_old_value_at_end():
    sc = scenario([{"kind": "motor_inertia", "joint": "pan", "value": 5.0, "start": 0.1, "end": 0.2},
                   {"kind": "static_friction", "joint": "tilt", "scale": 2.0, "start": 0.15}])
    loop = build_loop(sc, "afb")
    dof = loop.dadr
    vals = probe(loop, lambda lp, k: (lp.model.dof_armature[dof[0]], lp.model.dof_frictionloss[dof[1]]))
    assert vals[99, 0] == 2.7 and vals[100, 0] == 5.0 and vals[199, 0] == 5.0 and vals[200, 0] == 2.7
    assert vals[149, 1] == 0.4 and vals[150, 1] == pytest.approx(0.8) and vals[-1, 1] == pytest.approx(0.8)
    assert loop.true_params.Fs == pytest.approx((3.1, 0.8)) and loop.true_params.J == pytest.approx((2.7, 1.5))


def test_event_falls_on_the_first_tick_at_or_after_its_time():
    sc = scenario([{"kind": "torque_step", "joint": "pan", "value": 1.0, "start": 0.1005, "end": 0.2}])
    d = _dist(build_loop(sc, "afb"))
    assert d[100, 0] == 0.0 and d[101, 0] == 1.0 and d[199, 0] == 1.0 and d[200, 0] == 0.0


def test_drift_is_linear_updated_every_10_ms_and_then_held():
    sc = scenario([{"kind": "viscous_friction", "joint": "pan", "value": 1.31, "start": 0.2, "end": 0.7,
                    "profile": "drift"}])
    loop = build_loop(sc, "no_afb")
    v = probe(loop, lambda lp, k: lp.model.dof_damping[lp.dadr[0]])
    every = int(round(DRIFT_UPDATE_S * 1000))
    assert v[199] == 0.31 and v[200] == 0.31
    for k in (250, 300, 450):
        assert v[k] == pytest.approx(0.31 + 1.0 * (k - 200) / 500)
        assert v[k + every - 1] == v[k]  # held between updates
    assert v[700] == 1.31 and v[-1] == 1.31


def test_payload_changes_the_tilt_body_consistently():
    sc = scenario([{"kind": "payload", "mass": 0.5, "start": 0.0}])
    loop = build_loop(sc, "afb")
    m = loop.model
    for a in loop.actions:
        a.apply(loop, 0)
    assert m.body_mass[m.body("tilt_link").id] == pytest.approx(1.12)
    d = mujoco.MjData(m)
    q2 = 0.3
    d.qpos[loop.qadr] = [0.0, q2]
    mujoco.mj_forward(m, d)
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)  # mujoco 4 signature
    m2, l2, mp, g = 0.62, 0.6, 0.5, 9.81
    tilt = loop.dadr[1]
    # about the pivot: rod m2 l2²/3 + point mp l2² + armature (the rod's axial inertia is along x, unaffected)
    assert M[tilt, tilt] == pytest.approx(m2 * l2**2 / 3 + mp * l2**2 + 1.5, rel=1e-9)
    assert d.qfrc_bias[tilt] == pytest.approx((0.5 * m2 + mp) * g * l2 * math.cos(q2), rel=1e-9)
    assert m.body_subtreemass[m.body("tilt_link").id] == pytest.approx(m2 + mp)  # mj_setConst ran


def test_a_payload_updates_the_truth_the_metrics_read_and_reset_restores_it():
    sc = scenario([{"kind": "payload", "mass": 0.5, "start": 0.2}], duration=0.4)
    vr = run_variant(sc, "afb")
    true, g = vr.loop.true_params, 9.81
    # the equivalent uniform rod: the tilt body's mass, and its centre of mass (l2/2) where gravity acts
    assert true.m2 == pytest.approx(1.12) and 0.5 * true.m2 * g * true.l2 == pytest.approx((0.31 + 0.5) * g * 0.6)
    assert true.J == (2.7, 1.5) and true.Fs == (3.1, 0.4)  # what the metrics read: unchanged by a payload
    vr.loop.reset()  # the events' first action: every parameter back to nominal, the truth with it
    assert vr.loop.true_params.m2 == pytest.approx(0.62) and vr.loop.true_params.l2 == pytest.approx(0.6)


def _foreign_subscripts(tree: ast.AST) -> list[str]:
    """``obj.attr[...]`` on an object other than ``self`` (a key that is a string is a lookup, not an array
    index), and setattr / object.__setattr__ calls, as ``line: source``."""
    bad = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Subscript) and isinstance(node.value, ast.Attribute):
            root = node.value
            while isinstance(root, ast.Attribute):
                root = root.value
            key = node.slice
            if not (isinstance(root, ast.Name) and root.id == "self") and not (
                    isinstance(key, ast.Constant) and isinstance(key.value, str)):
                bad.append(f"{node.lineno}: {ast.unparse(node)}")
        elif isinstance(node, ast.Call):
            f = ast.unparse(node.func)
            if f in ("setattr", "object.__setattr__"):
                bad.append(f"{node.lineno}: {ast.unparse(node)}")
    return bad


def test_no_event_module_indexes_another_objects_arrays():
    """Events change the plant, the encoder and the actuator through their owners' methods, never by writing
    (or reading) another object's arrays: an ast scan of every events module of the package."""
    pkg = Path(events_module.__file__).parent.parent
    modules = sorted(pkg.rglob("events*.py"))
    assert modules
    for path in modules:
        assert _foreign_subscripts(ast.parse(path.read_text())) == [], path
    # the scan does catch what it looks for
    old = "law.gains[G_TAUMAX, ji] = v\nencoder.params[idx] = v\nobject.__setattr__(new, field, vals)\nx = m.a[0]"
    assert len(_foreign_subscripts(ast.parse(old))) == 4


@ENGINES
def test_rerun_gives_the_same_record(engine):
    sc = scenario([{"kind": "motor_inertia", "joint": "tilt", "scale": 2.0, "start": 0.1},
                   {"kind": "torque_limit", "joint": "pan", "value": 5.0, "start": 0.2}], duration=0.4, engine=engine)
    loop = build_loop(sc, "afb")
    loop.run()
    first = loop.record.data[: loop.record.size].copy()
    assert loop.law.torque_limit[0] == 5.0
    loop.run()
    np.testing.assert_array_equal(first, loop.record.data[: loop.record.size])


def test_torque_disturbances_compile_into_the_array():
    T = TWO_PI
    sc = scenario([
        {"kind": "torque_sine", "joint": "pan", "amplitude": 2.0, "start": 0.0, "phase": 0.5},
        {"kind": "torque_sine", "joint": "pan", "amplitude": 1.0, "start": 1.0, "end": 2.0, "period": 0.25},
        {"kind": "torque_pulse", "joint": "tilt", "value": 3.0, "start": 0.5, "width": 0.05},
        {"kind": "torque_step", "joint": "tilt", "value": -1.0, "start": 2.5},
    ], duration=3.0)
    d = _dist(build_loop(sc, "afb"))
    t = np.arange(3000) * 1e-3
    want = 2.0 * np.sin(TWO_PI * t / T + 0.5) + np.where((t >= 1.0 - 1e-12) & (t < 2.0 - 1e-12),
                                                         np.sin(TWO_PI * t / 0.25), 0.0)
    np.testing.assert_allclose(d[:, 0], want, atol=1e-12)
    assert np.count_nonzero(d[:, 1] == 3.0) == 50 and d[500, 1] == 3.0 and d[549, 1] == 3.0 and d[550, 1] == 0.0
    assert np.all(d[2500:, 1] == -1.0) and np.all(d[550:2500, 1] == 0.0)


def test_random_torque_is_band_limited_seeded_and_exact_rms():
    ev = {"kind": "torque_random", "joint": "pan", "std": 0.7, "bandwidth": 5.0, "start": 1.0, "end": 9.0}
    a = _dist(build_loop(scenario([ev], duration=10.0), "afb"))[:, 0]
    b = _dist(build_loop(scenario([ev], duration=10.0), "afb"))[:, 0]
    c = _dist(build_loop(scenario([ev], duration=10.0), "afb", seed=3))[:, 0]
    own = _dist(build_loop(scenario([{**ev, "seed": 5}], duration=10.0), "afb"))[:, 0]
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c) and not np.allclose(a, own)
    w = a[1000:9000]
    assert np.all(a[:1000] == 0) and np.all(a[9000:] == 0)
    assert math.sqrt(np.mean(w**2)) == pytest.approx(0.7, rel=1e-12) and abs(w.mean()) < 1e-12
    spec = np.abs(np.fft.rfft(w))
    f = np.fft.rfftfreq(len(w), 1e-3)
    assert spec[f > 5.0].max() < 1e-9 * spec.max()


@ENGINES
def test_encoder_faults_through_a_run(engine):
    cpr = 16384
    sc = scenario([
        {"kind": "encoder_dropout", "start": 0.2, "end": 0.25},
        {"kind": "encoder_glitch", "counts": 40, "start": 0.4},
        {"kind": "encoder_noise", "noise_counts": 30.0, "start": 0.6, "end": 0.7},
        {"kind": "encoder_resolution", "counts_per_rev": 512, "start": 0.8, "end": 0.9},
    ], duration=1.0, engine=engine)
    loop = build_loop(sc, "no_afb")
    assert loop.noise_always and np.any(loop.noise != 0.0)  # noise pre-drawn although the base noise is 0
    loop.run()
    y, q = loop.record["y"], loop.record["q"]
    ideal = np.floor(q * cpr / TWO_PI) * TWO_PI / cpr
    step = TWO_PI / cpr
    np.testing.assert_allclose(y[:200], ideal[:200], atol=1e-12)
    assert np.all(y[200:250] == y[199]) and not np.allclose(y[250], y[199])  # held, then live again
    np.testing.assert_allclose(y[400] - ideal[400], 40 * step, atol=1e-12)  # one tick off by 40 counts
    np.testing.assert_allclose(y[401], ideal[401], atol=1e-12)
    noise = (y - ideal) / step
    assert np.all(noise[500:600] == 0) and noise[600:700].std() > 15 and np.all(noise[700:800] == 0)
    coarse = y[800:900] / (TWO_PI / 512)
    np.testing.assert_allclose(coarse, np.round(coarse), atol=1e-9)
    np.testing.assert_allclose(y[900:], ideal[900:], atol=1e-12)
    assert loop.encoder.params[ENC_NOISE] == 0.0


@ENGINES
def test_torque_limit_fault_saturates_and_is_restored(engine):
    sc = scenario([{"kind": "torque_limit", "joint": "pan", "scale": 0.1, "start": 0.0, "end": 0.5}], duration=1.0,
                  engine=engine)
    vr = run_variant(sc, "afb")
    tau = vr.record["tau"][:, 0]
    assert np.max(np.abs(tau[:500])) <= 4.0 + 1e-12 and np.max(np.abs(tau[:500])) == pytest.approx(4.0)
    assert np.max(np.abs(tau[500:])) > 4.0  # the start needs more: restored to 40
    u = vr.loop.uadr[0]
    assert list(vr.loop.model.actuator_ctrlrange[u]) == [-40.0, 40.0] and vr.loop.law.torque_limit[0] == 40.0


def test_event_list_in_metrics_and_spans_for_the_recording():
    sc = scenario([{"kind": "torque_pulse", "joint": "pan", "value": 1.0, "start": 0.1, "width": 0.02, "label": "knock"},
                   {"kind": "payload", "mass": 0.2, "start": 0.3}], duration=0.5)
    assert event_spans(sc) == [(0.1, pytest.approx(0.12), "knock"), (0.3, None, "payload +0.2 kg at the tilt tip (step)")]
    vr = run_variant(sc, "no_afb")
    assert vr.metrics["events"] == event_records(sc)
    assert [e["kind"] for e in vr.metrics["events"]] == ["torque_pulse", "payload"]
    assert vr.metrics["from_first_event"]["t_from"] == 0.1 and vr.metrics["from_first_event"]["ticks"] == 400
    np.testing.assert_array_equal(vr.record["tau_dist"][100:120, 0], 1.0)


def test_shortened_run_drops_later_events():
    sc = scenario([{"kind": "motor_inertia", "joint": "pan", "value": 9.0, "start": 0.8}], duration=1.0)
    loop = build_loop(sc, "afb", duration=0.5)
    assert all(a.tick < loop.ticks for a in loop.actions)
    loop.run()
    assert loop.model.dof_armature[loop.dadr[0]] == 2.7
