"""The experiments layer: every generated block has an experiment, the docs match the stored results, a stale or
changed result is caught, and verify's sample is stratified and moves with the seed."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from pantilt_mj.experiments import Experiment, Results, catalog, evaluator, job
from pantilt_mj.experiments.docs import MARK, check_markers, doc_files, render_all
from pantilt_mj.experiments.results import load, load_all, save, stale_reasons
from pantilt_mj.experiments.verify import plan, verify

ROOT = Path(__file__).resolve().parents[1]


def _copy_docs(dst: Path) -> Path:
    for f in doc_files(ROOT):
        out = dst / f.relative_to(ROOT)
        out.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(f, out)
    return dst


def test_every_marker_has_one_experiment_and_every_experiment_result_is_stored():
    cat = catalog()
    check_markers(cat, ROOT)
    for name, exp in cat.items():  # a measured one (timings) is made after the commit it measures
        assert exp.measured or load(name, ROOT) is not None, f"results/{name}.json missing: experiments run {name}"


def test_no_stored_result_is_stale():
    stale = {n: why for n, e in catalog().items()
             if (stored := load(n, ROOT)) is not None or not e.measured
             if (why := stale_reasons(e, stored, ROOT))}
    assert not stale, f"regenerate with pantilt-mj experiments run NAME: {stale}"


def test_the_docs_match_the_stored_results_and_an_edited_figure_is_caught(tmp_path):
    cat = catalog()
    results = load_all(list(cat), ROOT)
    root = _copy_docs(tmp_path)
    assert not render_all(cat, results, root, check=True).diffs
    f = root / "docs" / "controllers.md"
    text = f.read_text(encoding="utf-8")
    m = next(m for m in MARK.finditer(text) if m["name"] == "baselines")
    body = m["body"]
    i = next(k for k, ch in enumerate(body) if ch.isdigit())
    f.write_text(text[:m.start("body") + i] + str((int(body[i]) + 1) % 10) + text[m.start("body") + i + 1:],
                 encoding="utf-8")
    found = render_all(cat, results, root, check=True)
    assert list(found.diffs) == ["docs/controllers.md"]
    assert "as the stored results render it" in found.diffs["docs/controllers.md"]
    render_all(cat, results, root, check=False)  # a render repairs it
    assert f.read_text(encoding="utf-8") == (ROOT / "docs" / "controllers.md").read_text(encoding="utf-8")


def test_a_marker_without_an_experiment_is_an_error(tmp_path):
    from pantilt_mj.experiments import ExperimentError

    root = _copy_docs(tmp_path)
    (root / "docs" / "extra.md").write_text("<!-- build:nobody -->\n42\n<!-- /build:nobody -->\n")
    with pytest.raises(ExperimentError, match="'nobody'.*no experiment"):
        check_markers(catalog(), root)


def test_a_declared_marker_missing_from_the_docs_is_an_error(tmp_path):
    from pantilt_mj.experiments import ExperimentError

    root = _copy_docs(tmp_path)
    f = root / "docs" / "afb.md"
    f.write_text("".join(p for p in MARK.split(f.read_text(encoding="utf-8"))[::3]), encoding="utf-8")
    with pytest.raises(ExperimentError, match="declares marker '(afb-eps2|answer.variants)', which no doc holds"):
        check_markers(catalog(), root)


# a toy experiment: its job kind doubles a number; its rows live in a scratch results/ folder

@evaluator("test.double")
def _double(args: dict) -> dict:
    return {"y": 2.0 * args["x"]}


def _toy(n_strata: int = 3, per: int = 4, version: int = 1) -> Experiment:
    jobs = [job(f"s{s}/r{r}", "test.double", x=float(10 * s + r)) for s in range(n_strata) for r in range(per)]
    return Experiment("toy", "a toy", (), lambda: jobs, lambda _res: {}, version=version,
                      stratum=lambda j: j["id"].split("/")[0])


def _stored(exp: Experiment, root: Path) -> dict:
    from pantilt_mj.experiments.execute import execute

    save(exp, execute(exp.jobs()), 0.0, root)
    return load(exp.name, root)


def test_plan_takes_every_stratum_before_a_second_row_and_moves_with_the_seed():
    exp = _toy()
    rows = [{**j, "out": {}, "cost_s": 1.0} for j in exp.jobs()]
    order = plan({"toy": (exp, rows)}, seed=0)
    assert len(order) == 12 and sorted(exp.stratum_of(r) for _, r in order[:3]) == ["s0", "s1", "s2"]
    seen = {r["id"] for seed in range(4) for _, r in plan({"toy": (exp, rows)}, seed)[:3]}
    assert seen == {r["id"] for r in rows}  # successive seeds (commits) together check every row, 3 at a time
    other = _toy(n_strata=2)
    mixed = plan({"toy": (exp, rows), "other": (other, [{**j, "out": {}} for j in other.jobs()])}, seed=0)
    assert [n for n, _ in mixed[:4]] == ["toy", "other", "toy", "other"]  # experiments' strata interleaved


def test_verify_passes_on_its_own_rows_and_names_a_changed_one(tmp_path):
    (tmp_path / "docs").mkdir()
    exp = _toy()
    stored = _stored(exp, tmp_path)
    cat = {"toy": exp}
    assert verify(cat, ["toy"], tmp_path, budget_s=1e6, workers=1).ok
    stored["rows"][5]["out"]["y"] += 1e-12  # one stored figure, off in its last bits
    (tmp_path / "results" / "toy.json").write_text(json.dumps(stored))
    v = verify(cat, ["toy"], tmp_path, budget_s=1e6, workers=1)
    assert not v.ok and [m[:2] for m in v.mismatches["toy"]] == [(stored["rows"][5]["id"], "y")]


def test_a_changed_definition_is_stale(tmp_path):
    exp = _toy()
    stored = _stored(exp, tmp_path)
    assert stale_reasons(exp, stored, tmp_path) == []
    assert stale_reasons(_toy(per=5), stored, tmp_path) == ["its definition changed"]
    assert stale_reasons(_toy(version=2), stored, tmp_path) == ["its definition changed"]
    v = verify({"toy": _toy(version=2)}, ["toy"], tmp_path, 60.0, 1)
    assert v.stale == {"toy": ["its definition changed"]} and not v.ok


def test_a_changed_input_file_is_stale(tmp_path):
    sc = tmp_path / "s.toml"
    sc.write_text("a = 1\n")
    base = _toy()
    exp = Experiment("toy", "a toy", (), base.jobs, base.render, inputs=lambda: [sc])
    stored = _stored(exp, tmp_path)
    assert stored["inputs"]["s.toml"] and stale_reasons(exp, stored, tmp_path) == []
    sc.write_text("a = 2\n")
    assert stale_reasons(exp, stored, tmp_path)[0].startswith("inputs changed: s.toml")


def test_results_render_needs_a_stored_result():
    from pantilt_mj.experiments import ExperimentError

    with pytest.raises(ExperimentError, match="pantilt-mj experiments run library"):
        catalog()["library"].render(Results())


@pytest.mark.slow
def test_verify_catches_a_planted_change_of_a_default_gain(tmp_path):
    """A scratch copy of the checkout whose baselines' default Kp is off by 1e-9 relative: verify of the stored
    pd row fails (and passes on the unchanged copy's row of another experiment)."""
    for d in ("pantilt_mj", "models", "scenarios", "sweeps", "docs", "results"):
        shutil.copytree(ROOT / d, tmp_path / d, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy2(ROOT / "README.md", tmp_path / "README.md")
    f = tmp_path / "pantilt_mj" / "control" / "base.py"
    src = f.read_text(encoding="utf-8")
    planted = src.replace('"Kp": kd * np.asarray(Gamma1, dtype=float)', '"Kp": kd * np.asarray(Gamma1, dtype=float) * (1 + 1e-9)')
    assert planted != src, "the default gain rule moved: update this test's planted change"
    f.write_text(planted, encoding="utf-8")
    env = {**os.environ, "PYTHONPATH": str(tmp_path)}
    cmd = [sys.executable, "-m", "pantilt_mj.cli", "experiments", "verify", "baselines", "--match", "/pd",
           "--workers", "1", "--no-progress", "--seed", "0"]
    p = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert p.returncode == 1, p.stdout + p.stderr
    assert "baselines/pd: axes.pan" in p.stdout and "differ from the stored ones" in p.stdout


def test_rows_with_a_repeated_id_are_not_stored(tmp_path):
    exp = _toy()
    rows = [{**j, "out": {}, "cost_s": 0.0} for j in exp.jobs()]
    with pytest.raises(ValueError, match="job ids repeat"):
        save(exp, [*rows, rows[0]], 0.0, tmp_path)
    assert not (tmp_path / "results" / "toy.json").exists()
