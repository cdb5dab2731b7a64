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


TUNED = ROOT / "scenarios" / "tuned" / "contest.toml"


def test_the_shipped_tuned_contest_is_the_recipes_output_and_its_ablation_differs_only_by_Ka() -> None:
    """scenarios/tuned/contest.toml: the recipe's tuned.toml (every contestant tuned), plus one hand-added
    variant, classic AFB at its tuned gains with K_a = 0 (the acceleration feedback switched off)."""
    import tomllib

    raw = tomllib.loads(TUNED.read_text())
    contest = tomllib.loads((ROOT / "scenarios" / "contest.toml").read_text())
    tuned = [v for v in raw["variants"] if v.endswith("_tuned")]
    assert {v.removesuffix("_tuned") for v in tuned} <= set(contest["variants"]) and "no_afb_tuned" in tuned
    ka0 = raw["variants"]["afb_classic_tuned_ka0"]
    ref = raw["variants"]["afb_classic_tuned"]
    assert ka0["controller"] == {**ref["controller"], "Ka": [0.0, 0.0]}
    evaluated = tomllib.loads((ROOT / "sweeps" / "contest.toml").read_text())["variants"]
    assert set(tuned) <= set(evaluated)  # the held-out evaluation runs every tuned contestant


WHEN = sorted((ROOT / "scenarios" / "when").glob("*.toml"))


def test_every_condition_runs_the_tuned_contestants_against_the_tuned_no_afb() -> None:
    """scenarios/when/*.toml: each extends the tuned contest, compares with no_afb_tuned at the tunes' horizon and
    pins its verdict with [expect] checks (docs/when-afb-helps.md's conditions); the when experiment's list is
    the folder's."""
    from pantilt_mj.experiments.catalog import when
    from pantilt_mj.scenario.schema import load_scenario

    assert len(WHEN) >= 10
    assert sorted(n for n, _ in when.WHEN) == [f.stem for f in WHEN]
    for f in WHEN:
        sc = load_scenario(f)
        assert sc.compare.baseline == "no_afb_tuned" and "afb_classic_tuned_ka0" in sc.variants, f.name
        assert sc.expect is not None and len(sc.expect.checks) >= 2, f.name


@pytest.mark.slow
@pytest.mark.parametrize("path", WHEN, ids=[p.stem for p in WHEN])
def test_each_conditions_verdict_holds(path: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """The conditions live beside the library (not in it: the golden and two-engine nets need not rerun the
    same tuned controllers twelve times), so their [expect] checks run here."""
    code = main(["compare", str(path), "--check", "--out", str(tmp_path), "--no-record"])
    out = capsys.readouterr()
    assert code == 0, out.out[-3000:] + out.err


def _tuned_on() -> list[Path]:
    from pantilt_mj.experiments.catalog import when

    names = [n for n, _ in when.TUNED_ON]
    return [ROOT / "scenarios" / "tuned" / f"{n}.toml" for n in names]


def test_the_disturbance_tunes_are_the_recipes_output_on_their_own_disturbance() -> None:
    """scenarios/tuned/{broadband,sine_6hz,offperiod}.toml: each tuned variant is a contestant of its base (the
    default gains against that disturbance), tuned and judged on the same events; the K_a = 0 ablation differs
    by K_a alone; the baseline is the tuned no-AFB law and [expect] pins the verdict."""
    import tomllib

    from pantilt_mj.scenario.schema import load_scenario

    files = _tuned_on()
    assert len(files) == 3 and sorted(p.name for p in (ROOT / "scenarios" / "tuned").glob("*.toml")) == sorted(
        [TUNED.name, *(p.name for p in files), *(f"{p.stem}_base.toml" for p in files)])
    for f in files:
        raw, base = tomllib.loads(f.read_text()), load_scenario(f.with_name(f"{f.stem}_base.toml"))
        tuned = [v for v in raw["variants"] if v.endswith("_tuned")]
        assert {v.removesuffix("_tuned") for v in tuned} == set(base.variants), f.name
        assert raw["variants"]["afb_classic_tuned_ka0"]["controller"] == {
            **raw["variants"]["afb_classic_tuned"]["controller"], "Ka": [0.0, 0.0]}, f.name
        sc = load_scenario(f)
        assert sc.events == base.events and sc.compare.baseline == "no_afb_tuned", f.name
        assert sc.expect is not None and len(sc.expect.checks) >= 4, f.name


@pytest.mark.slow
@pytest.mark.parametrize("path", _tuned_on(), ids=lambda p: p.stem)
def test_each_disturbance_tunes_verdict_holds(path: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    code = main(["compare", str(path), "--check", "--out", str(tmp_path), "--no-record"])
    out = capsys.readouterr()
    assert code == 0, out.out[-3000:] + out.err
