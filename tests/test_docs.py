"""The documentation stands on its own: nothing points outside the repository; the pieces it promises exist."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")), *sorted((ROOT / "models").iterdir()),
        *sorted((ROOT / "scenarios").iterdir())]
OUTSIDE = ("../shared", "shared/paper", "paper-notes", "DESIGN.md", "EXAMPLES.md")


@pytest.mark.parametrize("path", [p for p in DOCS + sorted((ROOT / "pantilt_mj").rglob("*.py")) if p.is_file()],
                         ids=lambda p: str(p.relative_to(ROOT)))
def test_nothing_points_outside_the_repository(path):
    text = path.read_text(encoding="utf-8", errors="replace")
    found = [w for w in OUTSIDE if w in text]
    assert not found, f"{path.relative_to(ROOT)} refers to {found}"


def test_relative_links_in_the_docs_resolve():
    for doc in [p for p in DOCS if p.suffix == ".md"]:
        for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", doc.read_text(encoding="utf-8")):
            if "://" in target:
                continue
            assert (doc.parent / target).exists(), f"{doc.relative_to(ROOT)}: broken link {target}"


def test_licence_citation_glossary_and_readings():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert (ROOT / "LICENSE").read_text().startswith("MIT License") and "MIT" in readme
    assert "## Citation" in readme and "Sanem Evren Han and Mustafa Unel" in readme
    assert "Python ≥ 3.11" in readme.split("## Quickstart")[0]
    assert "mesa-vulkan-drivers" in readme
    glossary = (ROOT / "docs" / "glossary.md").read_text(encoding="utf-8")
    for term in ("AFB", "CHGO", "HGO", "r_h", "ϑ̂", "Φ̂", "**W", '"measured"', '"desired"', "`afb`", "`no_afb`",
                 "`afb_desired`", "Printed law", "desired-compensation reading"):
        assert term in glossary, term
    readings = (ROOT / "docs" / "paper-readings.md").read_text(encoding="utf-8")
    for eq in ("(1)", "(6)", "(16)", "(18)", "(21)", "(22)", "(23)", "(33)", "(42)", "Tables 1-2"):
        assert eq in readings, eq
