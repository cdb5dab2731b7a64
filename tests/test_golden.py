"""Every shipped scenario and variant, 2 s each on both engines, gives the metrics stored in
tests/golden/library_2s.json to the bit: a refactor cannot move a number unnoticed.

A change meant to move numbers regenerates the file (tests/golden/metrics.py says how) in a commit
whose message says what moved and why.
"""
import json
from pathlib import Path

import pytest

from golden.metrics import library_metrics  # tests/ is on sys.path (rootdir conftest-less import)

STORED = Path(__file__).parent / "golden" / "library_2s.json"


@pytest.fixture(scope="module")
def now():
    return json.loads(json.dumps(library_metrics(2.0)))  # the same JSON round trip as the stored file


def moved(stored: dict, now: dict) -> list[str]:
    """Every metric of ``stored`` (scenario -> engine -> variant -> metric) that ``now`` gives otherwise."""
    diffs = []
    for sc, engines in stored.items():
        for engine, variants in engines.items():
            assert sorted(now[sc][engine]) == sorted(variants), f"{sc} [{engine}]: variants changed"
            for v, metrics in variants.items():
                got = now[sc][engine][v]
                for key in sorted(set(metrics) | set(got)):
                    if metrics.get(key) != got.get(key):
                        diffs.append(f"{sc} [{engine}] {v} {key}: stored {metrics.get(key)!r}, now {got.get(key)!r}")
    return diffs


@pytest.mark.slow
def test_the_library_reproduces_its_stored_metrics(now):
    stored = json.loads(STORED.read_text())
    assert sorted(now) == sorted(stored), "scenario list changed: regenerate tests/golden/library_2s.json"
    diffs = moved(stored, now)
    assert not diffs, f"{len(diffs)} metrics moved:\n" + "\n".join(diffs[:40])


def test_the_paper_scenario_reproduces_its_stored_metrics():
    """The fast subset's share of the net: the paper scenario on the compiled engine."""
    stored = {"paper": {"compiled": json.loads(STORED.read_text())["paper"]["compiled"]}}
    now = json.loads(json.dumps(library_metrics(2.0, engines=("compiled",), scenarios=("paper",))))
    diffs = moved(stored, now)
    assert not diffs, f"{len(diffs)} metrics moved:\n" + "\n".join(diffs[:40])


@pytest.mark.slow
def test_both_engines_agree(now):
    for sc, engines in now.items():
        assert engines["compiled"] == engines["python"], sc
