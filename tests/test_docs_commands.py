"""The commands docs/ shows as runnable work, page by page, in the order written.

The convention: an HTML comment ``<!-- runnable -->`` on the line before a ```` ```bash ```` fence
marks the block as commands a reader types, in order, from a checkout where the README's quickstart
has run (``runs/paper/`` exists) with the virtual environment activated. Every line of such a block is
a command (a trailing ``\\`` continues it; ``# ...`` is a comment), and nothing in it is output. The
marker does not show on a rendered page.

Each page's runnable blocks run in one scratch folder holding copies of scenarios/ and docs/ (so a
command that remakes a shipped picture writes into the copy, not the checkout) and the quickstart's
``runs/paper/``, with the Python running the tests first on PATH (what ``. .venv/bin/activate``
does). The small variant is what runs here and in CI: a command of ``test_readme.SHORT`` gets that
``--duration`` (replacing the one written), so each takes seconds; the rest runs as written. Running
them takes about a minute, so that test is slow (``pytest -m "not slow"`` checks only the convention). ``view``
and ``screenshot`` may exit 2 on a machine without a display or a graphics adapter, as long as they say
why (``test_readme.run_like_a_user``).

Left unmarked, because CI cannot run them: the cluster recipes (docs/sweeps.md's TLS cluster,
docs/contest.md's ``dask scheduler``/``dask worker`` tunes: they need machines or background servers),
the leaderboard on a LocalCluster and the tunes (minutes of wall time on many workers, no duration
that keeps them meaningful), synopses with placeholders (``SCENARIO``, ``DIR``, ``[--flags]``), the
benchmarks (timings, run by hand: docs/performance.md) and transcripts (a command with its output in
one plain fence: the figures docs/ quotes are stored experiments, checked by `pantilt-mj experiments render
--check` and `verify`, docs/experiments.md).
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest

from test_readme import readme_commands, run_like_a_user, small_variant

ROOT = Path(__file__).resolve().parent.parent
MARKER = "<!-- runnable -->"
BLOCK = re.compile(re.escape(MARKER) + r"\n```bash\n(.*?)```", re.S)
def runnable_commands(text: str) -> list[str]:
    """The commands of a page's runnable blocks, in order (continuations joined, comments dropped)."""
    out = []
    for block in BLOCK.findall(text):
        for line in block.replace("\\\n", " ").splitlines():
            line = re.sub(r"(^|\s+)#.*$", "", line).strip()
            if line:
                out.append(line)
    return out


PAGES = {p.name: p for p in sorted((ROOT / "docs").glob("*.md")) if MARKER in p.read_text(encoding="utf-8")}


def test_every_marker_stands_before_a_bash_block_of_commands():
    for name, page in PAGES.items():
        text = page.read_text(encoding="utf-8")
        assert text.count(MARKER) == len(BLOCK.findall(text)), f"docs/{name}: {MARKER} not before a ```bash fence"
        for cmd in runnable_commands(text):
            assert ".venv/bin/" not in cmd, f"docs/{name}: {cmd!r}: the venv is activated (README)"
    assert {"recording.md", "engine.md", "results.md", "sensing.md"} <= set(PAGES)


def test_the_small_variant_shortens_only_runs():
    assert small_variant("pantilt-mj run paper --variant afb") == "pantilt-mj run paper --variant afb --duration 0.5"
    assert small_variant("pantilt-mj compare x.toml --duration 62.8 --force") == \
        "pantilt-mj compare x.toml --duration 6.3 --force"
    assert small_variant("pantilt-mj plot a.json b.png") == "pantilt-mj plot a.json b.png"
    assert small_variant("pantilt-mj compare s/*.toml --check --out o", check=False) == \
        "pantilt-mj compare s/*.toml --out o --duration 6.3"
    assert runnable_commands(f"{MARKER}\n```bash\n# a comment\npantilt-mj run a \\\n  --force   # why\n```\n") == \
        ["pantilt-mj run a    --force"]


@pytest.fixture(scope="module")
def quickstart(tmp_path_factory) -> Path:
    """A scratch folder after the README's quickstart (its small variant): scenarios/, docs/, runs/paper/."""
    base = tmp_path_factory.mktemp("quickstart")
    shutil.copytree(ROOT / "scenarios", base / "scenarios")
    shutil.copytree(ROOT / "docs", base / "docs")
    line = readme_commands()[0]
    assert " compare scenarios/paper.toml" in line
    run_like_a_user(small_variant(line), base)
    return base


@pytest.mark.slow
@pytest.mark.parametrize("page", list(PAGES))
def test_the_pages_commands_work_in_the_order_written(page, quickstart, tmp_path):
    work = tmp_path / "checkout"
    shutil.copytree(quickstart, work)
    cmds = runnable_commands(PAGES[page].read_text(encoding="utf-8"))
    assert cmds
    for cmd in cmds:
        run_like_a_user(small_variant(cmd), work)
