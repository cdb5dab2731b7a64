"""Hostile scenario numbers ("Safe under attack, second pass"): sizes past what the machine holds, finite but absurd
physical values, strings where numbers belong, sensor keys that do nothing. Each is refused by the schema, exit 2,
one line naming the key; nothing is allocated or run first."""

from __future__ import annotations

from pathlib import Path

import pytest

from pantilt_mj import bounds as B
from pantilt_mj.cli.app import main

SENSOR = '[sensing]\nacceleration = "sensor"\n'
EVENT = '[simulation]\nduration = 10.0\n[[events]]\n'

# (attack, TOML text, words the one-line error must hold)
ATTACKS = [
    # unbounded sizes: each sizes an allocation or a loop
    ("latency_1e9", SENSOR + "latency_ticks = 1000000000\n", ["sensing.latency_ticks", "1000000000"]),
    ("latency_int64_max", SENSOR + f"latency_ticks = {2**63 - 1}\n", ["sensing.latency_ticks", "less than"]),
    ("encoder_latency_1e9", "[encoder]\nlatency_samples = 1000000000\n", ["encoder.latency_samples"]),
    ("compute_delay_huge", "[simulation]\ncompute_delay_ticks = 1000000\n", ["simulation.compute_delay_ticks"]),
    ("counts_per_rev_int64_max", f"[encoder]\ncounts_per_rev = {2**63 - 1}\n", ["encoder.counts_per_rev"]),
    ("noslip_1e9", "[plant]\nnoslip_iterations = 1000000000\n", ["plant.noslip_iterations"]),
    ("duration_1e12", "[simulation]\nduration = 1e12\n", ["simulation.duration"]),
    ("run_ticks_past_bound", "[simulation]\nduration = 2e5\ncontrol_rate = 1000.0\n",
     ["simulation.duration", "control ticks"]),
    ("control_rate_1e12", "[simulation]\nduration = 1.0\ncontrol_rate = 1e12\n", ["simulation.control_rate"]),
    ("timestep_tiny", "[plant]\ntimestep = 1e-300\n", ["plant.timestep"]),
    ("glitch_int64_max", EVENT + f'kind = "encoder_glitch"\nat = 1.0\ncounts = {2**63 - 1}\n', ["events.0.counts"]),
    ("event_resolution_huge", EVENT + f'kind = "encoder_resolution"\nat = 1.0\ncounts_per_rev = {2**62}\n',
     ["events.0.counts_per_rev"]),
    # numbers that overflow: finite, absurd
    ("noise_density_1e300", SENSOR + "noise_density = 1e300\n", ["sensing.noise_density"]),
    ("bias_1e300", SENSOR + "bias = 1e300\n", ["sensing.bias"]),
    ("bias_minus_1e300", SENSOR + "bias = -1e300\n", ["sensing.bias", "greater than"]),
    ("plant_l2_1e300", "[plant]\nl2 = 1e300\n", ["plant.l2", "100"]),
    ("nominal_l2_1e300", "[nominal]\nl2 = 1e300\n", ["nominal.l2"]),
    ("nominal_l1_1e200", "[nominal]\nl1 = 1e200\n", ["nominal.l1"]),
    ("plant_mass_1e300", "[plant]\nm2 = 1e300\n", ["plant.m2"]),
    ("plant_inertia_1e300", "[plant]\nJ = [1e300, 1.0]\n", ["plant.J.0"]),
    ("plant_friction_table_1e300", "[plant]\nFs = { pan = 1e300, tilt = 0.4 }\n", ["plant.Fs.pan"]),
    ("observer_gain_1e300", "[observer]\nbeta1 = 1e300\n", ["observer.beta1"]),
    ("controller_gain_1e300", "[controller]\nLambda = [1e300, 12.0]\n", ["controller.Lambda"]),
    ("payload_1e300", EVENT + 'kind = "payload"\nat = 1.0\nmass = 1e300\n', ["events.0.mass"]),
    ("torque_step_1e300", EVENT + 'kind = "torque_step"\njoint = "pan"\nat = 1.0\nvalue = 1e300\n',
     ["events.0.value"]),
    # strings (and bools) where numbers belong
    ("duration_string", '[simulation]\nduration = "0.3"\n', ["simulation.duration", "valid number", "'0.3'"]),
    ("seed_string", '[simulation]\nseed = "7"\n', ["simulation.seed", "valid integer", "'7'"]),
    ("latency_string", SENSOR + 'latency_ticks = "1"\n', ["sensing.latency_ticks", "valid integer"]),
    ("noise_string", SENSOR + 'noise_density = "0.01"\n', ["sensing.noise_density", "valid number"]),
    ("duration_bool", "[simulation]\nduration = true\n", ["simulation.duration", "valid number"]),
    ("seed_float", "[simulation]\nseed = 7.0\n", ["simulation.seed", "valid integer"]),
    ("per_joint_string", '[plant]\nJ = ["1", 2]\n', ["plant.J.0", "valid number"]),
    ("event_time_string", EVENT + 'kind = "torque_step"\njoint = "pan"\nat = "1.0"\nvalue = 1.0\n',
     ["events.0.at", "valid number"]),
    # keys that do nothing: sensor keys under the observer
    *[(f"observer_{key}", f"[sensing]\n{key} = {value}\n", [f"sensing.{key}", "applies to the sensor only"])
      for key, value in (("noise_density", 0.01), ("bias", 0.5), ("bandwidth_hz", 100.0), ("latency_ticks", 2),
                         ("quantisation", 0.001))],
    ("explicit_observer_bias", '[sensing]\nacceleration = "observer"\nbias = 0.5\n', ["sensing.bias", "sensor only"]),
]


def _file(tmp_path: Path, name: str, text: str) -> Path:
    f = tmp_path / f"{name}.toml"
    f.write_text(f"# attack: {name}\n{text}", encoding="utf-8")
    return f


def test_attacks_are_named_uniquely():
    assert len({a[0] for a in ATTACKS}) == len(ATTACKS)


@pytest.mark.parametrize("name, text, words", ATTACKS, ids=[a[0] for a in ATTACKS])
def test_attack_is_refused_in_one_line(name, text, words, tmp_path, capsys):
    f = _file(tmp_path, name, text)
    assert main(["validate", str(f)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"error: {f}: "), err
    assert "Traceback" not in err and all(w in err for w in words), err


@pytest.mark.parametrize("text", [
    "[simulation]\nduration = 60\n",  # an integer where a float is expected stays fine (shipped files write it)
    SENSOR + "noise_density = 0.01\nbias = 0.1\nbandwidth_hz = 100.0\nlatency_ticks = 2\nquantisation = 0.001\n",
    # the sensor's defaults written out do nothing either way (sweeps/accel_source.toml's observer point)
    '[sensing]\nacceleration = "observer"\nnoise_density = 0.0\nbias = 0.0\nlatency_ticks = 1\nquantisation = 0.0\n',
    SENSOR + f"latency_ticks = {B.MAX_DELAY_TICKS.limit}\n",  # the bound itself is allowed
    "[plant]\nl1 = 100.0\nl2 = 100\n",
], ids=["int_for_float", "sensor_keys_under_sensor", "observer_with_sensor_defaults", "latency_at_bound",
        "lengths_at_bound"])
def test_what_a_real_scenario_writes_still_validates(text, tmp_path, capsys):
    f = _file(tmp_path, "fine", text)
    assert main(["validate", str(f)]) == 0, capsys.readouterr().err


def test_a_1e9_latency_is_refused_by_compare_before_it_runs(tmp_path, capsys):
    f = _file(tmp_path, "latency", SENSOR + "latency_ticks = 1000000000\n")
    out = tmp_path / "out"
    assert main(["compare", str(f), "--duration", "0.2", "--no-record", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "sensing.latency_ticks" in err and "Traceback" not in err, err
    assert not out.exists() or not any(out.rglob("*"))


def test_a_duration_flag_past_the_run_bound_is_refused(tmp_path, capsys):
    f = _file(tmp_path, "short", "[simulation]\nduration = 0.2\n")
    assert main(["compare", str(f), "--duration", "1e9", "--no-record", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--duration" in err and "control ticks" in err, err


def test_every_bound_states_its_reason_in_the_scenario_reference():
    readme = (Path(__file__).resolve().parent.parent / "scenarios" / "README.md").read_text(encoding="utf-8")
    bounds = {k: v for k, v in vars(B).items() if k.startswith(("MAX_", "MIN_"))}
    assert bounds and all(isinstance(b, B.Bound) and b.why for b in bounds.values())
    assert [k for k, b in bounds.items() if b.says() not in readme] == []
