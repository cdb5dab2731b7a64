"""compare.json's structure: the report's axes and criteria, and the paper's published Tables 1-2 only where the
scenario is the paper's own experiment ([compare] paper_tables). No simulation: runs with made-up metrics."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import pytest

from pantilt_mj.output.report import format_tables
from pantilt_mj.runner import PAPER_TABLES, REPORT_CRITERIA, compare_summary
from pantilt_mj.scenario.schema import load_scenario, scenario_from_dict

ROOT = Path(__file__).resolve().parent.parent


def _run(scale: float, axes: tuple[str, ...] = ("pan", "tilt")) -> SimpleNamespace:
    crit = {"worst_e_deg": 1.0 * scale, "rms_e_deg": 0.5 * scale, "rms_tau": 4.0 * scale}
    ax = {a: {**crit, "last_period": {"rms_e_deg": 0.25 * scale}} for a in axes}
    return SimpleNamespace(metrics={"axes": ax, "from_first_event": {"axes": {a: dict(crit) for a in axes}},
                                    "controller": "hybrid", "status": "completed", "timing": {}})


def _summary(paper_tables: bool) -> dict:
    sc = scenario_from_dict({"compare": {"paper_tables": paper_tables}}, Path("s.toml"))
    return compare_summary(sc, {"afb": _run(0.5), "no_afb": _run(1.0)})


def test_ratios_cover_the_reports_axes_and_criteria():
    s = _summary(False)
    assert s["axes"] == ["pan", "tilt"] and s["criteria"] == list(REPORT_CRITERIA)
    for ax in s["axes"]:
        for c in s["criteria"]:
            assert s["ratios"]["afb"][ax][c] == pytest.approx(0.5)
            assert s["ratios"]["afb"][ax]["from_first_event"][c] == pytest.approx(0.5)


def test_the_papers_tables_only_where_the_scenario_asks():
    assert "paper" not in _summary(False)
    paper = _summary(True)["paper"]
    assert paper["pan"]["rms_e_deg"] == {"afb": 0.22, "no_afb": 0.42, "ratio": pytest.approx(0.22 / 0.42)}
    assert set(paper) == set(PAPER_TABLES)
    assert load_scenario(ROOT / "scenarios" / "paper.toml").compare.paper_tables
    assert not load_scenario(ROOT / "scenarios" / "payload_step.toml").compare.paper_tables


def test_printed_tables_show_the_papers_columns_only_with_its_figures():
    labels = {"afb": "with AFB", "no_afb": "without AFB"}
    with_paper, without = format_tables(_summary(True), labels), format_tables(_summary(False), labels)
    row = next(ln for ln in with_paper.splitlines() if "paper: with AFB" in ln)
    assert row.split()[-3:] == ["0.52", "0.52", "1.00"]  # the paper's own ratios (Table 1: worst, RMS e, RMS τ)
    assert "(paper 0.52)" in format_tables(_summary(True), labels, wide=True)
    assert "paper" not in without and "Table 1. Pan axis" in without and "Table 2. Tilt axis" in without
