"""Property tests (Hypothesis): random scenario documents, sweep documents and flag values end in exit 0 or
one error line (exit 2), never a traceback (issue 23). Bounded and derandomized, so CI runs the same
examples every time in well under a minute; numbers stay small enough that a valid document is cheap."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pantilt_mj.cli.app import build_parser, main
from pantilt_mj.errors import UserError
from pantilt_mj.sim.events import EVENT_KINDS

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "scenarios" / "paper.toml"
SETTINGS = settings(max_examples=40, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])

scalars = st.one_of(st.floats(-100, 100), st.sampled_from([math.nan, math.inf, -math.inf, 0.0, 1e-9]),
                    st.integers(-10, 2000), st.booleans(), st.text(max_size=12))
values = st.one_of(scalars, st.lists(scalars, max_size=4))
# a sensor key's value: huge ints (up to TOML's int64), strings of numbers, non-finite and absurd floats
# (strings of printable ASCII: what TOML writes as is, so the error is the schema's, not a TOML syntax error)
sensor_values = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-2**63, 2**63 - 1),
                          st.sampled_from([0, 1, 2, 10**9, 2**63 - 1, 0.0, 0.01, 1e300, -1e300, math.nan]),
                          st.booleans(), st.integers(0, 5).map(str), st.floats(0, 10).map(repr),
                          st.text(st.characters(min_codepoint=32, max_codepoint=126), max_size=8))
SENSOR_KEYS = ["noise_density", "bias", "bandwidth_hz", "latency_ticks", "quantisation"]
sensing_sections = st.fixed_dictionaries(
    {}, optional={"acceleration": st.sampled_from(["observer", "sensor", "sensor", "mems", 1])}).flatmap(
    lambda head: st.dictionaries(st.sampled_from(SENSOR_KEYS + ["bogus"]), sensor_values, max_size=4).map(
        lambda keys: {**head, **keys}))
names = st.one_of(st.sampled_from(["afb", "no_afb", "x", "../x", "/abs", ".h", "a b", ""]), st.text(max_size=70))


def _section(keys: list[str]) -> st.SearchStrategy:
    return st.dictionaries(st.sampled_from(keys + ["bogus"]), values, max_size=4)


scenario_docs = st.fixed_dictionaries({}, optional={
    "name": names,
    "description": st.text(max_size=20),
    "simulation": _section(["duration", "control_rate", "seed", "compute_delay_ticks", "engine"]),
    "plant": _section(["J", "Fs", "Fv", "m1", "m2", "timestep", "stiffness", "backlash", "model"]),
    "encoder": _section(["counts_per_rev", "noise_counts", "side"]),
    "sensing": sensing_sections,
    "observer": _section(["eps1", "eps2", "alpha1", "alpha2"]),
    "controller": st.dictionaries(st.sampled_from(["kind", "Gamma1", "kappa", "Lambda", "period"]),
                                  st.one_of(values, st.sampled_from(["pd", "hybrid", "mod:C", "this:x", "os:path"])),
                                  max_size=3),
    "variants": st.dictionaries(names, st.dictionaries(st.sampled_from(["afb", "label", "controller"]), values,
                                                       max_size=2), max_size=3),
    "events": st.lists(st.dictionaries(st.sampled_from(["kind", "start", "end", "joint", "value", "mass"]),
                                       st.one_of(values, st.sampled_from(list(EVENT_KINDS))), max_size=5),
                       max_size=2),
})


def _toml_value(v: object) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, (int, str)):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return "{" + ", ".join(f"{json.dumps(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"  # type: ignore[union-attr]


def _toml(doc: dict) -> str:
    """A document as TOML: every top-level key on a line of its own, tables inline."""
    return "".join(f"{json.dumps(k)} = {_toml_value(v)}\n" for k, v in doc.items())


@pytest.mark.slow
@SETTINGS
@given(doc=scenario_docs)
def test_validate_of_any_scenario_document_is_ok_or_one_line(doc, tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_text(_toml(doc) or 'description = "empty"\n')
    assert main(["validate", str(f)]) in (0, 2)
    err = capsys.readouterr().err  # validate lists every problem of a file, one line each
    assert "Traceback" not in err and all(line.startswith("error: ") for line in err.splitlines()), err


@SETTINGS
@given(sensing=sensing_sections)
def test_validate_of_any_sensing_section_is_ok_or_one_line(sensing, tmp_path, capsys):
    """A [sensing] section of random sensor keys (huge ints, strings, non-finite floats): exit 0, or exit 2 and
    one line per problem, each naming a sensing key (validate lists every problem of a file); never a traceback,
    never an allocation the size of a hostile latency."""
    f = tmp_path / "s.toml"
    f.write_text(_toml({"sensing": sensing, "simulation": {"duration": 0.2}}))
    code = main(["validate", str(f)])
    err = capsys.readouterr().err
    assert code in (0, 2) and "Traceback" not in err, err
    lines = err.splitlines()
    assert (code == 0) == (lines == []), err
    assert all(line.startswith(f"error: {f}: sensing") for line in lines), err


sweep_docs = st.fixed_dictionaries({"base": st.just(str(PAPER))}, optional={
    "variants": st.one_of(st.lists(st.sampled_from(["afb", "no_afb", "nope"]), max_size=3), values),
    "baseline": st.sampled_from(["afb", "no_afb", "nope"]),
    "seeds": st.one_of(st.integers(-2, 4), st.lists(st.integers(-1, 5), max_size=3), values),
    "plant_perturbation": st.one_of(st.floats(-1, 2), values),
    "record": st.lists(st.integers(-1, 3), max_size=2),
    "axes": st.lists(st.dictionaries(
        st.sampled_from(["key", "values", "range", "distribution", "count", "name"]),
        st.one_of(values, st.sampled_from(["simulation.seed", "observer.eps1", "controller.kappa", "plant.J",
                                           "simulation.duration", "events.0.at", "uniform", "loguniform"])),
        max_size=4), max_size=3),
})


@pytest.mark.slow
@SETTINGS
@given(doc=sweep_docs)
def test_any_sweep_document_loads_or_is_one_line(doc, tmp_path):
    from pantilt_mj.sweep.spec import load_sweep

    f = tmp_path / "s.toml"
    f.write_text(_toml(doc))
    try:
        load_sweep(f)
    except UserError as exc:
        assert "\n" not in str(exc), str(exc)


COMMANDS = {
    "run": ["paper"], "compare": ["paper"], "linear": ["paper"], "plant-check": ["paper"], "estimators": [],
    "screenshot": ["x.rrd", "x.png"], "sweep": ["s.toml"], "sweep-report": ["store"], "plot": ["c.json", "x.png"],
    "validate": ["paper"],
}
FLAGS = ["--seed", "--duration", "--out", "--variant", "--engine", "--connect", "--z-norm", "--j-hat", "--delay-ticks",
         "--speed-seconds", "--counts-per-rev", "--noise-counts", "--width", "--height", "--workers", "--threads",
         "--scheduler", "--scheduler-timeout", "--variants", "--baseline", "--pair"]
flag_values = st.one_of(st.text(max_size=30), st.floats(allow_nan=True, allow_infinity=True).map(repr),
                        st.integers(-10**12, 10**12).map(str), st.just("1e308"), st.just("x" * 5000))


@pytest.mark.slow
@SETTINGS
@given(cmd=st.sampled_from(sorted(COMMANDS)), flag=st.sampled_from(FLAGS), value=flag_values)
def test_any_flag_value_parses_or_is_one_line(cmd, flag, value):
    try:
        build_parser().parse_args([cmd, *COMMANDS[cmd], flag, value])
    except UserError as exc:
        assert "\n" not in str(exc), str(exc)
    except SystemExit as exc:  # -h in the value: help, exit 0
        assert exc.code == 0
