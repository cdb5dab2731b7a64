"""Scenarios that extend (issue 20): `extends = "paper"`, key-by-key merge, variants_only, [expect], errors by file."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from pantilt_mj.errors import ScenarioError
from pantilt_mj.library import model_file
from pantilt_mj.scenario.schema import load_scenario
from test_user_controllers import PD

CLI = [sys.executable, "-m", "pantilt_mj.cli"]

MINE = PD.format(kp=[820.0, 182.0], kd=[41.0, 13.0])  # a user's PD (tests/test_user_controllers.py)


@pytest.mark.slow  # a compare subprocess of the paper's variants
def test_three_lines_run_the_papers_variants_and_the_users(tmp_path: Path) -> None:
    (tmp_path / "mine.py").write_text(MINE)
    (tmp_path / "mine.toml").write_text('extends = "paper"\n[variants.mine]\ncontroller = { kind = "mine:C" }\n')
    p = subprocess.run([*CLI, "validate", "--merged", "mine.toml"], cwd=tmp_path, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    merged = tomllib.loads(p.stdout.split("\n", 2)[2])  # after the "ok" line and the comment naming the chain
    assert list(merged["variants"]) == ["afb", "no_afb", "afb_desired", "mine"]
    assert merged["controller"]["K1"] == [30.0, 10.0] and "name" not in merged
    assert len(merged["expect"]["checks"]) == len(load_scenario(model_file().parent.parent / "scenarios" /
                                                                "paper.toml").expect.checks)
    p = subprocess.run([*CLI, "compare", "mine.toml", "--duration", "0.05", "--no-record", "--out", "out"],
                       cwd=tmp_path, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    summary = json.loads((tmp_path / "out" / "mine" / "compare.json").read_text())
    assert list(summary["variants"]) == ["afb", "no_afb", "afb_desired", "mine"]
    assert summary["variants"]["mine"]["controller"] == "mine:C"


def _files(tmp_path: Path, files: dict[str, str]) -> None:
    for name, text in files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text)


def test_tables_merge_key_by_key_and_expect_is_inherited_unless_replaced(tmp_path: Path) -> None:
    _files(tmp_path, {"a.toml": 'extends = "paper"\n[simulation]\nduration = 3.0\n[variants.afb]\nlabel = "x"\n',
                      "b.toml": 'extends = "a.toml"\n[expect]\nstatus = "completed"\n'})
    a, b = load_scenario(tmp_path / "a.toml"), load_scenario(tmp_path / "b.toml")
    assert a.simulation.duration == 3.0 and a.simulation.control_rate == 1000.0
    assert a.variants["afb"].label == "x" and a.variants["afb"].afb is True
    assert a.name == "a" and b.name == "b"
    assert len(a.expect.checks) > 5 and b.expect.checks == []
    assert b.simulation.duration == 3.0  # through two files


def test_variants_only_keeps_a_subset_and_the_checks_about_it(tmp_path: Path) -> None:
    _files(tmp_path, {"s.toml": 'extends = "paper"\nvariants_only = ["no_afb", "afb_desired"]\n'})
    sc = load_scenario(tmp_path / "s.toml")
    assert list(sc.variants) == ["no_afb", "afb_desired"]
    metrics = [c.metric for c in sc.expect.checks]
    assert metrics and not any(m.startswith(("variants.afb.", "ratios.afb.")) for m in metrics)
    assert "ratios.afb_desired.pan.rms_e_deg" in metrics
    _files(tmp_path, {"t.toml": 'extends = "paper"\nvariants_only = ["nope"]\n'})
    with pytest.raises(ScenarioError, match=r"t\.toml: variants_only: no such variant .* got 'nope'"):
        load_scenario(tmp_path / "t.toml")


def test_errors_name_the_file_that_set_the_bad_key(tmp_path: Path) -> None:
    _files(tmp_path, {"lib/base.toml": 'description = "base"\n[controller]\nK9 = [1.0, 1.0]\n',
                      "child.toml": 'extends = "lib/base.toml"\n[simulation]\nseed = 1\n'})
    with pytest.raises(ScenarioError, match=r"^\S*lib/base\.toml: controller\.K9: unknown key"):
        load_scenario(tmp_path / "child.toml")
    _files(tmp_path, {"lib/ok.toml": 'description = "base"\n',
                      "child2.toml": 'extends = "lib/ok.toml"\n[simulation]\nsed = 1\n'})
    with pytest.raises(ScenarioError, match=r"^\S*child2\.toml: simulation\.sed: unknown key"):
        load_scenario(tmp_path / "child2.toml")
    _files(tmp_path, {"c1.toml": 'extends = "c2.toml"\n', "c2.toml": 'extends = "c1.toml"\n'})
    with pytest.raises(ScenarioError, match=r"extends: 'c1.toml' leads back to .* \(a cycle\)"):
        load_scenario(tmp_path / "c1.toml")
    _files(tmp_path, {"d.toml": 'extends = "nothere"\n'})
    with pytest.raises(ScenarioError, match=r"d\.toml: extends: no file .* and no shipped scenario"):
        load_scenario(tmp_path / "d.toml")


def test_paths_resolve_beside_the_file_that_set_them(tmp_path: Path) -> None:
    (tmp_path / "lib").mkdir()
    shutil.copy(model_file(), tmp_path / "lib" / "m.xml")
    (tmp_path / "lib" / "mine.py").write_text(MINE)
    _files(tmp_path, {"lib/base.toml": 'description = "b"\nplant = { model = "m.xml" }\n'
                      '[variants.mine]\ncontroller = { kind = "mine:C" }\n',
                      "elsewhere/child.toml": 'extends = "../lib/base.toml"\nsimulation = { duration = 0.01 }\n'})
    from pantilt_mj.runner import run_variant

    sc = load_scenario(tmp_path / "elsewhere" / "child.toml")
    assert sc.model_path() == (tmp_path / "lib" / "m.xml").resolve()
    vr = run_variant(sc, "mine")
    assert vr.metrics["status"] == "completed"
    assert list(vr.metrics["controller_sources"]) == [str((tmp_path / "lib" / "mine.py").resolve())]
