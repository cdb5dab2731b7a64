"""The README's shell commands, in the order written, as a new user types them on a fresh clone.

Each ```bash block's lines run in a scratch folder holding a copy of scenarios/ (so runs/ lands
there, not in the checkout), with `.venv/bin/` rewritten to the Python running the tests and
that Python's bin folder first on PATH (what `. .venv/bin/activate` does). The install steps,
the activation line and the test line itself are left out (CI makes the fresh venv, and the test
line is what runs this test). Durations are as written: this test is slow (`pytest -m "not slow"`
skips it).
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
BIN = Path(sys.executable).parent


def readme_commands() -> list[str]:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    out = []
    for block in re.findall(r"```bash\n(.*?)```", text, re.S):
        for line in block.splitlines():
            steps = [s.strip() for s in line.split("&&") if s.strip()]
            steps = [s for s in steps if not s.startswith(("python3 -m venv", ".venv/bin/pip ", ". .venv/bin/activate"))
                     and "pytest" not in s]
            if steps:
                out.append(" && ".join(s.replace(".venv/bin/", f"{BIN}/") for s in steps))
    return out


def test_the_readme_has_its_commands_in_order():
    cmds = readme_commands()
    kinds = [c.split()[1] if len(c.split()) > 1 else c for c in cmds]
    assert all(c.split()[0].endswith("pantilt-mj") for c in cmds), cmds
    assert kinds == ["compare", "compare", "run", "view", "screenshot"], cmds
    assert "--out runs/library" in cmds[1]  # the robustness line does not collide with the quickstart's runs/paper


def run_like_a_user(cmd: str, cwd: Path) -> None:
    """Run one command line in ``cwd`` with this Python's bin folder first on PATH (the activated venv);
    it must exit 0 without a traceback, except ``view`` and ``screenshot``, which may exit 2 on a machine
    without a display or a graphics adapter as long as they say so (and what to install)."""
    env = {**os.environ, "PATH": f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}"}
    p = subprocess.run(cmd, shell=True, cwd=cwd, capture_output=True, text=True, env=env, timeout=900)
    if " view " in cmd and p.returncode == 2:
        assert "no display" in p.stderr, p.stderr  # a headless box: one line, as the README says
        return
    if " screenshot " in cmd and p.returncode == 2:
        assert "mesa-vulkan-drivers" in p.stderr, p.stderr  # no graphics adapter: says what to install
        return
    assert p.returncode == 0, f"{cmd}\n{p.stdout[-2000:]}\n{p.stderr[-2000:]}"
    assert "Traceback" not in p.stderr


@pytest.mark.slow
def test_the_readmes_commands_work_in_the_order_written(tmp_path):
    shutil.copytree(ROOT / "scenarios", tmp_path / "scenarios")
    (tmp_path / "docs").mkdir()
    for cmd in readme_commands():
        run_like_a_user(cmd, tmp_path)
    assert (tmp_path / "runs" / "paper" / "compare.json").is_file()
    assert (tmp_path / "runs" / "library" / "robustness.csv").is_file()
    assert (tmp_path / "runs" / "single" / "paper" / "afb_desired" / "run.rrd").is_file()
