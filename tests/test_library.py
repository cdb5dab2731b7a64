"""The shipped files: the model and the scenario library are found from any folder, by name."""

from __future__ import annotations

import shutil
import tomllib
from pathlib import Path

import pytest

from pantilt_mj.cli.app import main
from pantilt_mj.errors import ScenarioError
from pantilt_mj.errors import UserError
from pantilt_mj.library import model_file, resolve_scenario, resolve_sweep, scenario_dir, shipped_scenarios, shipped_sweeps

ROOT = Path(__file__).resolve().parent.parent


def test_shipped_files_are_the_top_level_ones():
    assert model_file().resolve() == (ROOT / "models" / "pan_tilt.xml").resolve()
    assert scenario_dir().resolve() == (ROOT / "scenarios").resolve()
    assert "paper" in shipped_scenarios() and len(shipped_scenarios()) == len(list((ROOT / "scenarios").glob("*.toml")))


def test_pyproject_ships_them_as_package_data():
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert cfg["package-dir"]["pantilt_mj.models"] == "models"
    assert cfg["package-dir"]["pantilt_mj.scenarios"] == "scenarios"
    assert "*.xml" in cfg["package-data"]["pantilt_mj.models"]
    assert "*.toml" in cfg["package-data"]["pantilt_mj.scenarios"]
    assert cfg["package-dir"]["pantilt_mj.sweeps"] == "sweeps" and "pantilt_mj.sweeps" in cfg["packages"]
    assert "*.toml" in cfg["package-data"]["pantilt_mj.sweeps"]


def test_a_name_finds_a_shipped_sweep_and_a_miss_lists_them(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert set(shipped_sweeps()) == {p.stem for p in (ROOT / "sweeps").glob("*.toml")} >= {"seeds", "observer"}
    assert resolve_sweep("seeds") == resolve_sweep("seeds.toml") == shipped_sweeps()["seeds"]
    with pytest.raises(UserError, match=r"sedes: sweep file not found.*shipped: .*seeds"):
        resolve_sweep("sedes")
    assert main(["sweep", "sedes"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no shipped sweep of that name (shipped: " in err and "seeds" in err


def test_a_name_finds_a_shipped_scenario_and_a_path_wins(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert resolve_scenario("paper") == shipped_scenarios()["paper"]
    assert resolve_scenario("paper.toml") == shipped_scenarios()["paper"]
    (tmp_path / "paper.toml").write_text("# mine\n")
    assert resolve_scenario("paper.toml") == Path("paper.toml")  # a file that exists wins
    with pytest.raises(ScenarioError, match=r"papr: scenario file not found.*shipped: .*paper"):
        resolve_scenario("papr")


@pytest.mark.slow
def test_compare_by_name_from_another_folder(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["compare", "torque_limit", "--duration", "0.2", "--no-record", "--no-progress"]) == 0
    assert (tmp_path / "runs" / "torque_limit" / "compare.json").is_file()


def test_a_scenario_resolves_its_model_relative_to_itself(tmp_path, monkeypatch, capsys):
    d = tmp_path / "elsewhere"
    d.mkdir()
    shutil.copy(model_file(), d / "my_plant.xml")
    (d / "s.toml").write_text('# own plant\n[plant]\nmodel = "my_plant.xml"\n')
    monkeypatch.chdir(tmp_path)
    assert main(["validate", str(d / "s.toml")]) == 0
    (d / "my_plant.xml").unlink()
    assert main(["validate", str(d / "s.toml")]) == 2
    assert "plant.model: file not found" in capsys.readouterr().err


def test_a_scenario_in_a_folder_of_the_library_is_named_folder_slash_name(tmp_path, monkeypatch, capsys):
    from pantilt_mj.library import nested_scenarios

    monkeypatch.chdir(tmp_path)
    assert resolve_scenario("when/sine_6hz") == resolve_scenario("when/sine_6hz.toml") == \
        nested_scenarios()["when/sine_6hz"] == scenario_dir() / "when" / "sine_6hz.toml"
    assert {"tuned/contest", "long/soak", "when/nominal"} <= set(nested_scenarios())
    assert main(["validate", "tuned/contest"]) == 0
    (tmp_path / "when").mkdir()
    (tmp_path / "when" / "sine_6hz.toml").write_text("# mine\n")
    assert resolve_scenario("when/sine_6hz.toml") == Path("when/sine_6hz.toml")  # a file that exists wins
    assert main(["validate", "papr"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "(shipped: paper," in err and "pantilt-mj -h lists them" in err
