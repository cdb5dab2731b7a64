"""The README's shell commands, in the order written, as a new user types them on a fresh clone.

Each ```bash block's lines run in a scratch folder holding a copy of scenarios/ (so runs/ lands
there, not in the checkout), with `.venv/bin/` rewritten to the Python running the tests and
that Python's bin folder first on PATH (what `. .venv/bin/activate` does). The install steps,
the activation line and the test lines themselves are left out (CI makes the fresh venv, and the test
line is what runs this test). Each command runs in its small variant (:func:`small_variant`: a short
``--duration``, a compare's ``--check`` dropped): what the full-length commands print is the stored result of
the experiments they stand for (the library's [expect] checks: tests/test_scenarios.py on the stored runs, and
``pantilt-mj experiments verify`` reruns them), so this test checks that the commands work as written. It is
slow (`pytest -m "not slow"` skips it).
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
            if "pytest" in line:  # a test line (CI's, or the fast subset): what runs this test
                continue
            steps = [s.strip() for s in line.split("&&") if s.strip()]
            steps = [s for s in steps if not s.startswith(("python3 -m venv", ".venv/bin/pip ", ". .venv/bin/activate"))]
            if steps:
                out.append(" && ".join(s.replace(".venv/bin/", f"{BIN}/") for s in steps))
    return out


def test_the_readme_has_its_commands_in_order():
    cmds = readme_commands()
    kinds = [c.split()[1] if len(c.split()) > 1 else c for c in cmds]
    assert all(c.split()[0].endswith("pantilt-mj") for c in cmds), cmds
    assert kinds == ["compare", "compare", "run", "view", "screenshot"], cmds
    assert "--out runs/library" in cmds[1]  # the robustness line does not collide with the quickstart's runs/paper


#: the small variant: these subcommands get this --duration [s] (a compare one period, 2π s, which `plot`
#: needs; the estimators' window starts at 3 s)
SHORT = {"run": "0.5", "compare": "6.3", "estimators": "4"}


def small_variant(cmd: str, check: bool = True) -> str:
    """``cmd`` with the short ``--duration`` of its subcommand, if it has one in :data:`SHORT`; without
    ``check``, a compare's ``--check`` is dropped too (a scenario's [expect] holds at its own length only)."""
    words = cmd.split()
    if len(words) < 2 or Path(words[0]).name != "pantilt-mj" or words[1] not in SHORT:
        return cmd
    if not check:
        words = [w for w in words if w != "--check"]
    short = SHORT[words[1]]
    if "--duration" in words:
        i = words.index("--duration")
        return " ".join([*words[:i + 1], short, *words[i + 2:]])
    return f"{' '.join(words)} --duration {short}"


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
        run_like_a_user(small_variant(cmd, check=False), tmp_path)
    assert (tmp_path / "runs" / "paper" / "compare.json").is_file()
    assert (tmp_path / "runs" / "library" / "robustness.csv").is_file()
    assert (tmp_path / "runs" / "single" / "paper" / "afb_desired" / "run.rrd").is_file()
