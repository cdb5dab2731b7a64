"""Malformed scenario files: exit 2 and ONE line naming the file and the key, never a traceback.

The files are generated in tmp_path from the table below: (name, TOML text, text the message must hold).
"""

import subprocess
import sys

import pytest

from pantilt_mj.cli.app import main

SIM10 = "[simulation]\nduration = 10.0\n"


def ev(body: str, sim: str = SIM10) -> str:
    return sim + "\n[[events]]\n" + body + "\n"


CASES = [
    # wrong types
    ("wrong_type", '[simulation]\nduration = "long"\n', "simulation.duration"),
    ("wrong_type_bool", "[variants.afb]\nafb = 3\n", "variants.afb.afb"),
    ("wrong_type_list", "[controller]\nGamma1 = 20.0\n", "controller.Gamma1"),
    ("wrong_type_encoder", "[encoder]\ncounts_per_rev = 16384.5\n", "encoder.counts_per_rev"),
    # unknown keys
    ("unknown_top_key", "durration = 3.0\n", "durration: unknown key"),
    ("unknown_section_key", "[simulation]\nrate = 1000.0\n", "simulation.rate: unknown key"),
    ("unknown_section", "[simulations]\nduration = 3.0\n", "simulations: unknown key"),
    ("unknown_engine", '[simulation]\nengine = "fast"\n', "simulation.engine"),
    ("unknown_event_key", ev('kind = "torque_step"\njoint = "pan"\nstart = 1.0\nvalue = 1.0\namplitud = 2.0'),
     "events.0.amplitud: unknown key"),
    # missing required keys
    ("missing_variant_afb", '[variants.x]\nlabel = "x"\n', "variants.x.afb: required key missing"),
    ("missing_event_start", ev('kind = "torque_step"\njoint = "pan"\nvalue = 1.0'), "events.0.at: required key missing"),
    ("missing_event_kind", ev('joint = "pan"\nstart = 1.0'), "events.0.kind: required key missing"),
    ("missing_check_metric", "[[expect.checks]]\nmax = 1.0\n", "expect.checks.0.metric: required key missing"),
    # negative, NaN, infinite, zero
    ("negative_gain", "[controller]\nLambda = [40.0, -12.0]\n", "controller.Lambda"),
    ("nan_gain", "[controller]\nkappa = nan\n", "controller.kappa"),
    ("inf_duration", "[simulation]\nduration = inf\n", "simulation.duration"),
    ("zero_duration", "[simulation]\nduration = 0.0\n", "simulation.duration"),
    ("negative_period", "[controller]\nperiod = -6.28\n", "controller.period"),
    ("negative_counts", "[encoder]\ncounts_per_rev = -16\n", "encoder.counts_per_rev"),
    ("nan_event_value", ev('kind = "torque_step"\njoint = "pan"\nstart = 1.0\nvalue = nan'), "events.0.value"),
    ("negative_payload", ev('kind = "payload"\nstart = 1.0\nmass = -0.5'), "events.0.mass"),
    ("zero_torque_limit", ev('kind = "torque_limit"\njoint = "pan"\nstart = 1.0\nvalue = 0.0'), "events.0.value"),
    ("negative_noise_burst", ev('kind = "encoder_noise"\nstart = 1.0\nnoise_counts = -1.0'), "events.0.noise_counts"),
    ("negative_sine_period", ev('kind = "torque_sine"\njoint = "pan"\nstart = 0.0\namplitude = 1.0\nperiod = -2.0'),
     "events.0.period"),
    # events against the run's time range
    ("event_after_run", ev('kind = "torque_step"\njoint = "pan"\nstart = 12.0\nvalue = 1.0'),
     "events.0.at: not before the run's end"),
    ("event_end_after_run", ev('kind = "encoder_dropout"\nstart = 9.0\nend = 10.5'), "events.0.end: after the run's end"),
    ("pulse_past_run", ev('kind = "torque_pulse"\njoint = "pan"\nstart = 9.99\nvalue = 1.0\nwidth = 0.1'),
     "events.0.width"),
    ("negative_start", ev('kind = "encoder_dropout"\nstart = -1.0\nend = 1.0'), "events.0.start"),
    ("end_before_start", ev('kind = "motor_inertia"\njoint = "pan"\nstart = 5.0\nend = 2.0\nscale = 1.5'),
     "events.0.end: must be after `at`"),
    # overlapping events that cannot coexist
    ("overlap_same_parameter",
     SIM10 + '[[events]]\nkind = "static_friction"\njoint = "pan"\nstart = 1.0\nend = 5.0\nscale = 2.0\n'
     '[[events]]\nkind = "static_friction"\njoint = "pan"\nstart = 3.0\nvalue = 1.0\n',
     "events.1.at: overlaps events.0"),
    ("overlap_same_instant",
     SIM10 + '[[events]]\nkind = "torque_limit"\njoint = "tilt"\nstart = 2.0\nscale = 0.5\n'
     '[[events]]\nkind = "torque_limit"\njoint = "tilt"\nstart = 2.0\nscale = 0.4\n',
     "events.1.at: overlaps events.0"),
    ("overlap_sensor_faults",
     SIM10 + '[[events]]\nkind = "encoder_dropout"\nstart = 1.0\nend = 2.0\n'
     '[[events]]\nkind = "encoder_dropout"\nstart = 1.5\nend = 2.5\n',
     "events.1.at: overlaps events.0"),
    # event-specific rules
    ("unknown_event_kind", ev('kind = "earthquake"\nstart = 1.0'), "events.0.kind: unknown event kind"),
    ("unknown_joint", ev('kind = "torque_step"\njoint = "roll"\nstart = 1.0\nvalue = 1.0'), "events.0.joint"),
    ("drift_without_end", ev('kind = "viscous_friction"\njoint = "pan"\nstart = 1.0\nscale = 2.0\nprofile = "drift"'),
     "events.0.end: required with profile = 'drift'"),
    ("value_and_scale", ev('kind = "motor_inertia"\njoint = "tilt"\nstart = 1.0\nvalue = 2.0\nscale = 2.0'),
     "events.0.value: give exactly one of value and scale"),
    ("neither_value_nor_scale", ev('kind = "torque_limit"\njoint = "tilt"\nstart = 1.0'),
     "events.0.value: give exactly one of value and scale"),
    ("pulse_with_end", ev('kind = "torque_pulse"\njoint = "pan"\nstart = 1.0\nend = 2.0\nvalue = 1.0\nwidth = 0.1'),
     "events.0.end: not used by torque_pulse"),
    ("zero_glitch", ev('kind = "encoder_glitch"\nstart = 1.0\ncounts = 0'), "events.0.counts: must be nonzero"),
    ("bandwidth_above_nyquist", ev('kind = "torque_random"\njoint = "pan"\nstart = 1.0\nstd = 1.0\nbandwidth = 800.0'),
     "events.0.bandwidth: above half the control rate"),
    ("events_not_a_list", "events = 3\n", "events"),
    # files, syntax, and checks made when the plant is built
    ("model_missing", '[plant]\nmodel = "no/such/model.xml"\n', "plant.model: file not found"),
    ("toml_syntax", "[simulation\nduration = 3.0\n", "TOML syntax error"),
    ("toml_duplicate_key", "[simulation]\nduration = 3.0\nduration = 4.0\n", "TOML syntax error"),
    ("control_rate_not_divisor", "[simulation]\nduration = 1.0\ncontrol_rate = 300.0\n", "simulation.control_rate"),
    ("variant_controller_override", "[variants.afb]\nafb = true\ncontroller = { kappa = -1.0 }\n",
     "variants.afb.controller.kappa"),
    ("expect_status_unknown_variant", '[expect]\nstatus = { nope = "diverged" }\n', "expect.status.nope: no such variant"),
    ("check_min_above_max", '[[expect.checks]]\nmetric = "ratios.afb.pan.rms_e_deg"\nmin = 2.0\nmax = 1.0\n',
     "expect.checks.0"),
    ("trajectory_start", '[trajectory]\nstart = "sudden"\n', "trajectory.start"),
    ("plant_wrong_length", "[plant]\nJ = [1.0, 2.0, 3.0]\n", "plant.J"),
    # drive (compliance, backlash, actuator) and friction-solver keys
    ("negative_stiffness", "[plant]\nstiffness = [-1.0, 1e4]\n", "plant.stiffness"),
    ("zero_stiffness", "[plant]\nstiffness = [0.0, 1e4]\n", "plant.stiffness.pan: must be positive"),
    ("backlash_without_stiffness", "[plant]\nbacklash = [0.001, 0.0]\n", "plant.backlash.pan: needs plant.stiffness"),
    ("negative_backlash", "[plant]\nstiffness = [1e4, 1e4]\nbacklash = [-0.001, 0.0]\n", "plant.backlash"),
    ("negative_actuator_tau", "[plant]\nactuator_tau_s = [-0.001, 0.001]\n", "plant.actuator_tau_s"),
    ("zero_torque_constant", "[plant]\ntorque_constant_scale = [0.0, 1.0]\n", "plant.torque_constant_scale.pan"),
    ("cogging_fractional_periods", "[plant]\ncogging_amplitude = [0.1, 0.0]\ncogging_periods = [2.5, 0.0]\n",
     "plant.cogging_periods.pan"),
    ("encoder_side", '[encoder]\nside = "rotor"\n', "encoder.side"),
    ("solreffriction_length", "[plant]\nsolreffriction = [0.001]\n", "plant.solreffriction"),
    ("solimpfriction_range", "[plant]\nsolimpfriction = [1.5, 0.99, 0.001]\n", "plant.solimpfriction"),
    ("timestep_not_divisor", "[simulation]\nduration = 1.0\n[plant]\ntimestep = 0.0003\n", "simulation.control_rate"),
    ("negative_noslip", "[plant]\nnoslip_iterations = -1\n", "plant.noslip_iterations"),
    # ablation switches, learning-memory options, computation delay, attribution
    ("acc_in_delta_type", '[controller]\nacc_in_delta = "maybe"\n', "controller.acc_in_delta"),
    ("adaptation_regressor_bad", '[controller]\nadaptation_regressor = "guessed"\n', "controller.adaptation_regressor"),
    ("no_afb_feedforward_with_afb", "[controller]\nno_afb_feedforward = true\n",
     "controller.no_afb_feedforward: only for a variant with afb = false"),
    ("negative_q_filter", "[controller]\nq_filter_hz = -1.0\n", "controller.q_filter_hz"),
    ("q_filter_longer_than_period", "[controller]\nq_filter_hz = 0.1\n", "controller.q_filter_hz: the filter"),
    ("memory_leak_one", "[controller]\nmemory_leak = 1.0\n", "controller.memory_leak"),
    ("phi_min_length", "[controller]\nphi_min = [0.0, 0.0]\n", "controller.phi_min"),
    ("phi_bounds_crossed", "[controller]\nphi_min = [1.0, 0.0, 0.0, 0.0]\nphi_max = [0.5, 1.0, 1.0, 1.0]\n",
     "controller.phi_min: must not exceed phi_max"),
    ("negative_delay", "[simulation]\ncompute_delay_ticks = -1\n", "simulation.compute_delay_ticks"),
    ("duration_under_one_tick", "[simulation]\nduration = 0.0001\n",  # issue 23: passed validate, then IndexError
     "simulation.duration: shorter than one control tick (0.001 s), got 0.0001"),
    ("attribution_unknown_variant",
     '[[attribution.steps]]\npiece = "x"\nadded = "nope"\nremoved = "afb"\n', "attribution.steps.0.added: no such variant"),
    ("attribution_without_steps", '[attribution]\nbase = "no_afb"\n', "attribution.steps"),
]


def test_at_least_25_cases():
    assert len(CASES) >= 25 and len({c[0] for c in CASES}) == len(CASES)


@pytest.mark.parametrize("name, text, needle", CASES, ids=[c[0] for c in CASES])
def test_bad_scenario_is_one_line_exit_2(name, text, needle, tmp_path, capsys):
    f = tmp_path / f"{name}.toml"
    f.write_text(f"# bad scenario: {name}\n" + text, encoding="utf-8")
    for argv in (["validate", str(f)], ["compare", str(f), "--out", str(tmp_path / "out")]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1, err
        assert str(f) in err and needle in err, err
        assert "Traceback" not in err
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").rglob("*.json"))


def test_missing_and_undecodable_files(tmp_path, capsys):
    assert main(["validate", str(tmp_path / "absent.toml")]) == 2
    assert "absent.toml: scenario file not found" in capsys.readouterr().err
    bad = tmp_path / "latin1.toml"
    bad.write_bytes(b"# caf\xe9\n")
    assert main(["validate", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "latin1.toml: cannot read" in err and err.count("\n") == 1


def test_compare_validates_every_file_before_running_any(tmp_path, capsys):
    good = tmp_path / "good.toml"
    good.write_text("# fine\n[simulation]\nduration = 0.2\n")
    bad = tmp_path / "bad.toml"
    bad.write_text("# bad\n" + ev('kind = "earthquake"\nstart = 1.0'))
    assert main(["compare", str(good), str(bad), "--out", str(tmp_path / "out")]) == 2
    assert "bad.toml: events.0.kind" in capsys.readouterr().err
    assert not (tmp_path / "out" / "good").exists()


@pytest.mark.slow
@pytest.mark.parametrize("name, text, needle", [CASES[i] for i in (0, 24, 31, 42)], ids=lambda x: str(x)[:20])
def test_no_traceback_from_a_subprocess(name, text, needle, tmp_path):
    f = tmp_path / f"{name}.toml"
    f.write_text(f"# bad scenario: {name}\n" + text, encoding="utf-8")
    p = subprocess.run([sys.executable, "-m", "pantilt_mj.cli", "run", str(f), "--out", str(tmp_path / "out")],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, p.stderr
    assert "Traceback" not in p.stderr and p.stderr.count("\n") == 1
    assert str(f) in p.stderr and needle in p.stderr


def test_validate_reports_every_problem_in_a_file_and_other_commands_count_them(tmp_path, capsys):
    from pantilt_mj.cli import main

    f = tmp_path / "bad.toml"
    f.write_text('[controller]\nGamma1 = "x"\nLamda = [1.0, 2.0]\n[simulation]\nduration = -1\n')
    assert main(["validate", str(f)]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 3 and all(ln.startswith(f"error: {f}: ") for ln in err), err
    assert {ln.split(": ")[2] for ln in err} == {"controller.Lamda", "controller.Gamma1", "simulation.duration"}
    assert main(["run", str(f), "--no-record", "--out", str(tmp_path / "o")]) == 2
    one = capsys.readouterr().err
    assert one.count("\n") == 1 and "(and 2 more problems: pantilt-mj validate lists them)" in one
