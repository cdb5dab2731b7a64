"""The contest's recipe at small size (docs/contest.md): two variants tuned in turn with the same trial budget on
the same tuning set (a few trials, two seeds, short runs), then a held-out sweep of the tuned variants, so the
machinery cannot rot. The full-size figures are docs/contest.md's."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from pantilt_mj.cli.app import main

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.slow
def test_the_contest_recipe_at_small_size(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    prev = str(ROOT / "scenarios" / "contest.toml")
    budgets = []
    for v in ("pd", "afb_classic"):
        out = tmp_path / v
        argv = ["tune", prev, "--variant", v, "--trials", "3", "--seeds", "2", "--plant-perturbation", "0.1",
                "--duration", "0.5", "--workers", "1", "--out", str(out), "--no-progress"]
        assert main(argv) == 0, capsys.readouterr().err
        summary = json.loads((out / "tune.json").read_text())
        assert summary["n_trials"] == 3
        budgets.append(summary["torque_budget"])
        if (out / "tuned.toml").exists():
            prev = str(out / "tuned.toml")
    assert budgets[0] == budgets[1]  # the same budget for every controller
    text = (ROOT / "sweeps" / "contest.toml").read_text()
    tuned = [v for v in ("pd_tuned", "afb_classic_tuned") if f"[variants.{v}]" in Path(prev).read_text()]
    sweep = tmp_path / "eval.toml"
    sweep.write_text(f'base = "{prev}"\nvariants = {json.dumps(tuned + ["pd", "no_afb"])}\nbaseline = "no_afb"\n'
                     'seeds = [100, 101]\nplant_perturbation = 0.1\n'
                     + text[text.index("[[axes]]"):] + '\n')
    assert "plant_perturbation = 0.1" in text and "seeds = [100" in text
    assert main(["sweep", str(sweep), "--workers", "1", "--out", str(tmp_path / "eval"), "--no-progress"]) == 0
    manifest = json.loads((tmp_path / "eval" / "manifest.json").read_text())
    assert manifest["complete"] and manifest["rows_expected"] == 2 * 2 * (len(tuned) + 2)
