"""Scenario files as a user writes them: every file checked, suggestions for typos, TOML errors at their line."""

from __future__ import annotations

from pathlib import Path

import pytest

from pantilt_mj.cli.app import main
from pantilt_mj.scenario.schema import load_scenario

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.parametrize("text, needle", [
    ("", "empty scenario (no keys)"),
    ("# only a comment\n", "empty scenario (no keys)"),
    ("[simulation]\ndurration = 3\n", "simulation.durration: unknown key (did you mean 'duration'?)"),
    ("durration = 3\n", "durration: unknown key (did you mean 'simulation.duration'"),
    ("[variants.afb]\nafb = true\nlable = 'x'\n", "variants.afb.lable: unknown key (did you mean 'label'?)"),
    ("[variants.afb]\nafb = true\n[variants.afb.controller]\nGama1 = [1.0, 2.0]\n",
     "variants.afb.controller.Gama1: unknown key (did you mean 'Gamma1'?)"),
    ("[[expect.checks]]\nmetrc = 'x'\nmax = 1\n", "expect.checks.0.metrc: unknown key (did you mean 'metric'?)"),
    ("[simulation]\nduration = 10.0\n[[events]]\nkind = 'payload'\nat = 1.0\nmas = 0.5\n",
     "events.0.mas: unknown key (did you mean 'mass'?)"),
    ("[simulation\nduration = 3\n", "line 1, column 12: TOML syntax error: Expected ']'"),
    ("[simulation]\nduration = 3\n[simulation]\nseed = 1\n",
     "line 3, column 12: TOML syntax error: table [simulation] declared twice"),
    ("[simulation]\nduration = 10.0\n[[events]]\nkind = 'payload'\nat = 1.0\nstart = 2.0\nmass = 0.5\n",
     "events.0.start: give `at` or its alias `start`, not both"),
])
def test_helpful_one_line_errors(text, needle, tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_text(text, encoding="utf-8")
    assert main(["validate", str(f)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needle in err, err


def test_validate_checks_every_file_and_reports_each(tmp_path, capsys):
    bad1, bad2 = tmp_path / "a.toml", tmp_path / "b.toml"
    bad1.write_text("")
    bad2.write_text("[simulation]\nseed = -1\n")
    assert main(["validate", str(bad1), str(ROOT / "scenarios" / "paper.toml"), str(bad2), "torque_limit"]) == 2
    out, err = capsys.readouterr()
    assert "paper.toml: ok" in out and "torque_limit: ok" in out
    assert "a.toml: empty scenario" in err and "b.toml: simulation.seed" in err
    assert "2 of 4 files do not validate" in err


def test_event_time_is_at_and_start_is_its_alias(tmp_path):
    body = "[simulation]\nduration = 2.0\n[[events]]\nkind = 'torque_step'\njoint = 'pan'\nvalue = 1.0\n"
    a, b = tmp_path / "a.toml", tmp_path / "b.toml"
    a.write_text(body + "at = 0.5\n")
    b.write_text(body + "start = 0.5\n")
    assert load_scenario(a).events[0].start == load_scenario(b).events[0].start == 0.5


def test_shipped_scenarios_use_at():
    import tomllib

    for p in (ROOT / "scenarios").glob("*.toml"):
        for i, ev in enumerate(tomllib.loads(p.read_text(encoding="utf-8")).get("events", [])):
            assert "at" in ev and "start" not in ev, f"{p.name}: events.{i} should say `at`, not `start`"
