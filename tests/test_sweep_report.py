"""The sweep report: any pair, verdicts with Holm's correction, left-out runs counted, report.md, flags."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from pantilt_mj.cli.app import main
from pantilt_mj.sweep.report import compute_report, report_of_rows, sweep_manifest
from pantilt_mj.sweep.store import read_rows
from pantilt_mj.sweep.spec import load_sweep
from pantilt_mj.sweep.store import open_store
from marks import slow_but_the_first

ROOT = Path(__file__).resolve().parent.parent
FACTOR = {"no_afb": 1.0, "afb": 1.02, "afb_desired": 0.5}  # afb: no real difference; afb_desired: halves the error


def _store(tmp_path: Path, diverged: tuple[int, int, str] | None = None) -> Path:
    """A store of synthetic rows: 2 × 2 grid (eps1 × eps2), 8 seeds, 3 variants; the metric is the seed's
    baseline value × the variant's FACTOR × 3 % noise. ``diverged``: (point, seed, variant) marked diverged."""
    sw = tmp_path / "s.toml"
    sw.write_text(f'base = "{ROOT / "scenarios" / "paper.toml"}"\nseeds = 8\n'
                  '[[axes]]\nkey = "observer.eps1"\nvalues = [0.002, 0.005]\n'
                  '[[axes]]\nkey = "observer.eps2"\nvalues = [0.015, 0.03]\n')
    sweep = load_sweep(sw)
    store = open_store(tmp_path / "store", sweep, resume=False, force=False)
    rng = np.random.default_rng(3)
    for p in sweep.points:
        base = {f"{ax}_{c}": float(np.exp(rng.normal(np.log(0.2), 0.3))) for ax in ("pan", "tilt")
                for c in ("worst_e_deg", "rms_e_deg", "rms_tau")}
        for v in sweep.variants:
            row = {"point": p.point, "seed": p.seed, "variant": v, **p.values, "status": "completed", "reason": ""}
            row.update({k: x * FACTOR[v] * float(np.exp(rng.normal(0, 0.03))) for k, x in base.items()})
            if diverged == (p.point, p.seed, v):
                row.update(status="diverged", reason="|q| beyond the limit")
            store.add(row)
    return store.close()


@pytest.mark.slow
def test_any_pair_verdicts_holm_and_report_md(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = _store(tmp_path)
    assert main(["sweep-report", str(out), "--pair", "afb_desired:afb"]) == 0
    printed = capsys.readouterr().out
    rep = json.loads((out / "report.json").read_text())
    cell = rep["pairs"]["afb_desired"]["afb"]["pan_rms_e_deg"]
    assert cell["n"] == 32 and cell["method"] == "t" and cell["wins"] == 32 and cell["win_rate"] == 1.0
    assert cell["ci"][0] < cell["ratio"] < cell["ci"][1] < 1 and cell["ratio"] == pytest.approx(0.5 / 1.02, rel=0.02)
    assert cell["mean_a"] == pytest.approx(0.5 / 1.02 * cell["mean_b"], rel=0.03) and cell["unit"] == "°"
    # every variant over the baseline too: 3 comparisons × 6 metrics, one verdict each, Holm over 18
    assert set(rep["pairs"]) == {"afb", "afb_desired"} and set(rep["pairs"]["afb_desired"]) == {"no_afb", "afb"}
    assert len(rep["verdicts"]) == 18 and {v["comparisons"] for v in rep["verdicts"]} == {18}
    v = next(v for v in rep["verdicts"] if (v["a"], v["b"], v["metric"]) == ("afb_desired", "afb", "pan_rms_e_deg"))
    assert v["verdict"] == "better" and v["holds_after_holm"] is True
    assert v["text"].startswith("afb_desired beats afb on pan RMS e: ratio 0.4")
    assert "32/32 pairs, holds after Holm correction over 18 comparisons" in v["text"] and v["text"] in printed
    # afb is 2 % above no_afb with 3 % noise: whatever the verdict, it is computed, not assumed
    afb = next(v for v in rep["verdicts"] if (v["a"], v["b"], v["metric"]) == ("afb", "no_afb", "pan_rms_e_deg"))
    c = rep["pairs"]["afb"]["no_afb"]["pan_rms_e_deg"]
    assert (afb["verdict"] == "no difference shown") == (c["ci"][0] <= 1 <= c["ci"][1])
    md = (out / "report.md").read_text()
    assert v["text"] in md and "| afb_desired | afb | pan RMS e | 32 |" in md and "![ratio_afb_desired_over_afb" in md
    for name in ("ratio_afb_desired_over_afb_observer.eps1.png",
                 "heatmap_afb_desired_over_no_afb_observer.eps1_observer.eps2.png"):
        assert (out / name).stat().st_size > 0
    with open(out / "report.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert all(r["method"] and r["n"] for r in rows if r["kind"] in ("pair", "level"))
    assert rep["axis_labels"]["observer.eps1"] == "observer.eps1 (s)"


@pytest.mark.slow
def test_a_diverged_run_is_left_out_and_shown(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = _store(tmp_path, diverged=(3, 5, "afb"))  # point 3: eps1 = 0.005, eps2 = 0.03
    assert main(["sweep-report", str(out)]) == 0
    printed = capsys.readouterr().out
    rep = json.loads((out / "report.json").read_text())
    cell = rep["pairs"]["afb"]["no_afb"]["tilt_rms_tau"]
    assert (cell["n"], cell["n_diverged"], cell["n_failed"]) == (31, 1, 0)
    assert rep["pairs"]["afb_desired"]["no_afb"]["tilt_rms_tau"]["n_diverged"] == 0
    levels = rep["sensitivity"]["afb"]["no_afb"]["observer.eps1"]["pan_rms_e_deg"]["levels"]
    assert [(lv["value"], lv["n"], lv["n_diverged"]) for lv in levels] == [(0.002, 16, 0), (0.005, 15, 1)]
    assert "0.005: " in printed and "(left out 1 diverged)" in printed
    assert rep["failures"]["afb"] == {"runs": 32, "diverged": 1, "failed": 0}
    assert "left out: 1 diverged" in next(v["text"] for v in rep["verdicts"] if v["a"] == "afb")
    with open(out / "report.csv", newline="") as f:
        lv = [r for r in csv.DictReader(f) if r["kind"] == "level" and r["a"] == "afb" and r["value"] == "0.005"]
    assert {r["n_diverged"] for r in lv} == {"1"}


def test_too_few_pairs_give_no_interval(tmp_path: Path) -> None:
    sw = tmp_path / "s.toml"
    sw.write_text(f'base = "{ROOT / "scenarios" / "paper.toml"}"\nseeds = 2\nvariants = ["afb", "no_afb"]\n')
    sweep = load_sweep(sw)
    store = open_store(tmp_path / "store", sweep, resume=False, force=False)
    for p in sweep.points:
        for v, x in (("afb", 0.5), ("no_afb", 1.0)):
            store.add({"point": p.point, "seed": p.seed, "variant": v, "status": "completed", "reason": "",
                       **{f"{ax}_{c}": x for ax in ("pan", "tilt") for c in ("worst_e_deg", "rms_e_deg", "rms_tau")}})
    rep = compute_report(store.close())
    cell = rep["pairs"]["afb"]["no_afb"]["pan_rms_e_deg"]
    assert cell["method"] == "n too small" and cell["ci"] == [None, None] and cell["n"] == 2
    assert rep["verdicts"][0]["verdict"] == "n too small" and "n too small (2 seeds" in rep["verdicts"][0]["text"]


def test_a_report_of_rows_in_memory_is_the_stores(tmp_path: Path) -> None:
    """The rows as dicts, shuffled, with a Sweep's manifest fields: the same report as the store gives (less the
    store's folder, version and commit), pictures' rows included."""
    out = _store(tmp_path, diverged=(1, 3, "afb"))
    rows = read_rows(out).to_pylist()
    np.random.default_rng(0).shuffle(rows)
    mine, paired = report_of_rows(rows, sweep_manifest(load_sweep(tmp_path / "s.toml")), pairs=[("afb_desired", "afb")])
    theirs = compute_report(out, pairs=[("afb_desired", "afb")])
    assert paired.num_rows == 96 and mine["store"] == "" and mine["sweep_file"] == str(tmp_path / "s.toml")
    for k in ("store", "git_commit", "version"):
        mine.pop(k), theirs.pop(k)
    assert json.dumps(mine, sort_keys=True) == json.dumps(theirs, sort_keys=True)


@pytest.mark.parametrize("flags, msg", slow_but_the_first([
    (["--pair", "afb"], "--pair: must be A:B"),
    (["--pair", "afb:pid"], "--pair: 'pid' in afb:pid is not a variant of the sweep"),
    (["--pair", "afb:afb"], "compares a variant with itself"),
    (["--baseline", "pd"], "--baseline: 'pd' is not a variant of the sweep (has afb, no_afb, afb_desired)"),
]))
def test_bad_report_flags_are_one_line_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture, flags: list[str],
                                              msg: str) -> None:
    out = _store(tmp_path)
    assert main(["sweep-report", str(out), *flags]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and msg in err, err
