"""Attacks a hostile but plausible user would try (issue 23), each a test: names that try to escape
``--out``, planted links, concurrent writers, code in scenario files, damaged and full stores, sweep
specs that would lie. Every refusal is one line on stderr and exit 2; nothing outside ``--out`` changes."""

from __future__ import annotations

import json
import os
import socket
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from pantilt_mj.cli.app import main
from pantilt_mj.errors import UserError
from pantilt_mj.output import files
from pantilt_mj.output.files import Outputs

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "scenarios" / "paper.toml"
SHORT = ["--duration", "0.05", "--no-record"]


def _one_line(capsys) -> str:  # noqa: ANN001
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: ") and "Traceback" not in err, err
    return err


def _tree(folder: Path) -> dict[str, bytes | str]:
    """Every entry under ``folder``: a file's bytes, a link's target."""
    out: dict[str, bytes | str] = {}
    for p in sorted(folder.rglob("*")):
        key = str(p.relative_to(folder))
        out[key] = f"-> {os.readlink(p)}" if p.is_symlink() else (p.read_bytes() if p.is_file() else "dir")
    return out


def _scenario(folder: Path, text: str, stem: str = "s") -> Path:
    f = folder / f"{stem}.toml"
    f.write_text(text + '\n[simulation]\nduration = 0.05\n' if "[simulation]" not in text else text)
    return f


# -- 1. names are names --------------------------------------------------------------------------------

@pytest.mark.parametrize("text, needle", [
    ('name = "../../v"\n', "name: must be 1 to 64 letters"),
    ('name = "/etc/abs"\n', "name: must be 1 to 64 letters"),
    ('name = ".hidden"\n', "name: must be"),
    ('name = "a/b"\n', "name: must be"),
    (f'name = "{"n" * 250}"\n', "name: must be"),
    ('[variants."../x"]\nafb = true\n', "variants: variant name '../x' must be"),
    ('[variants."a b"]\nafb = true\n', "variants: variant name 'a b' must be"),
])
def test_a_name_that_is_a_path_is_refused_by_validate_and_run(text, needle, tmp_path, capsys):
    f = _scenario(tmp_path, text)
    assert main(["validate", str(f)]) == 2
    assert needle in _one_line(capsys)
    before = _tree(tmp_path)
    assert main(["run", str(f), "--out", str(tmp_path / "runs" / "here"), "--force", *SHORT]) == 2
    assert needle in _one_line(capsys)
    assert _tree(tmp_path) == before


def test_a_file_stem_that_is_no_name_needs_a_name(tmp_path, capsys):
    f = _scenario(tmp_path, "", stem=".sneaky")
    assert main(["validate", str(f)]) == 2
    assert "name: the default, the file's stem '.sneaky'" in _one_line(capsys)


def test_an_output_outside_the_root_is_refused(tmp_path):
    root = tmp_path / "out"
    for target in (root / ".." / "v" / "metrics.json", tmp_path / "elsewhere.json", Path("/etc/abs/metrics.json")):
        with pytest.raises(UserError, match="outside the output folder"):
            Outputs(force=True, root=root).add(target)
    assert not root.exists() and not (tmp_path / "v").exists()


def test_a_linked_variant_folder_is_not_written_or_deleted_through(tmp_path, capsys):
    victim = tmp_path / "victim"
    victim.mkdir()
    (victim / "run.rrd").write_bytes(b"keep me")
    (victim / "metrics.json").write_text("{}")
    out = tmp_path / "out"
    (out / "paper").mkdir(parents=True)
    (out / "paper" / "afb").symlink_to(victim, target_is_directory=True)
    before = _tree(tmp_path)
    assert main(["run", str(PAPER), "--out", str(out), "--force", *SHORT]) == 2
    assert "is a symbolic link" in _one_line(capsys)
    assert _tree(tmp_path) == before


def test_a_linked_output_file_is_refused(tmp_path):
    out = tmp_path / "out"
    (out / "s").mkdir(parents=True)
    (tmp_path / "victim.json").write_text("mine")
    (out / "s" / "metrics.json").symlink_to(tmp_path / "victim.json")
    with pytest.raises(UserError, match="is a symbolic link"):
        Outputs(force=True, root=out).add(out / "s" / "metrics.json")
    with pytest.raises(UserError, match="is a symbolic link"):
        Outputs(force=True, root=out).discard(out / "s" / "metrics.json")
    assert (tmp_path / "victim.json").read_text() == "mine"


# -- 2. staging that cannot be hijacked ----------------------------------------------------------------

def test_a_planted_staging_link_is_never_written_through(tmp_path, monkeypatch):
    victim = tmp_path / "victim.json"
    victim.write_text("secret")
    victim.chmod(0o600)
    target = tmp_path / "out" / "a.json"
    target.parent.mkdir()
    monkeypatch.setattr(files.secrets, "token_hex", lambda n: "0" * (2 * n))  # a name the attacker guessed
    files.temp_path(target).symlink_to(victim)
    with pytest.raises(UserError, match="a file or link is already there"):
        with Outputs(root=tmp_path / "out") as out:
            out.write_text(target, "mine")
    assert victim.read_text() == "secret" and stat.S_IMODE(victim.stat().st_mode) == 0o600
    assert not target.exists()


def test_staging_names_are_unpredictable_and_modes_as_before(tmp_path):
    target = tmp_path / "a.json"
    with Outputs() as out:
        first = out.stage(target)
        assert first.name.startswith(f".a.tmp-{os.getpid()}-") and first.name != files.temp_path(target).name
        out.write_text(target, "x")
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(target.stat().st_mode) == 0o644 & ~umask and not target.is_symlink()


def test_a_staged_file_swapped_for_a_link_is_not_committed(tmp_path):
    victim = tmp_path / "victim"
    victim.write_text("secret")
    target = tmp_path / "a.json"
    out = Outputs()
    tmp = out.stage(target)
    tmp.unlink()
    tmp.symlink_to(victim)
    with pytest.raises(UserError, match="replaced by a link"):
        out.commit()
    assert victim.read_text() == "secret" and not target.exists()


def test_the_old_predictable_staging_name_planted_changes_nothing_outside(tmp_path, capsys):
    victim = tmp_path / "victim.json"
    victim.write_text("secret")
    victim.chmod(0o600)
    out = tmp_path / "out"
    (out / "paper" / "afb").mkdir(parents=True)
    for pid in range(os.getpid(), os.getpid() + 3):
        (out / "paper" / "afb" / f".metrics.tmp-{pid}.json").symlink_to(victim)
    assert main(["run", str(PAPER), "--out", str(out), *SHORT]) == 0
    capsys.readouterr()
    metrics = out / "paper" / "afb" / "metrics.json"
    assert not metrics.is_symlink() and json.loads(metrics.read_text())["status"] == "completed"
    assert victim.read_text() == "secret" and stat.S_IMODE(victim.stat().st_mode) == 0o600


# -- 3. locks -----------------------------------------------------------------------------------------

def _plant_lock(folder: Path, pid: int, host: str | None = None) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    lock = folder / ".pantilt.lock"
    lock.write_text(json.dumps({"pid": pid, "host": host or socket.gethostname(), "started": "2026-01-01T00:00:00Z",
                                "command": "pantilt-mj run paper"}))
    return lock


def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


@pytest.mark.parametrize("argv", [["run", str(PAPER), *SHORT], ["compare", str(PAPER), *SHORT]])
def test_a_second_writer_of_a_run_folder_is_refused_naming_the_holder(argv, tmp_path, capsys):
    out = tmp_path / "out"
    lock = _plant_lock(out / "paper", os.getppid())  # a live process: the one holding the folder
    before = _tree(tmp_path)
    assert main([*argv, "--out", str(out)]) == 2
    err = _one_line(capsys)
    assert f"in use by pid {os.getppid()} on {socket.gethostname()}" in err and str(lock) in err
    assert _tree(tmp_path) == before


def test_a_lock_of_another_host_is_never_taken_over(tmp_path, capsys):
    out = tmp_path / "out"
    _plant_lock(out / "paper", _dead_pid(), host="elsewhere.example")
    assert main(["run", str(PAPER), "--out", str(out), *SHORT]) == 2
    assert "in use by pid" in _one_line(capsys)


def test_a_stale_lock_is_taken_over_with_a_note(tmp_path, capsys):
    out = tmp_path / "out"
    pid = _dead_pid()
    _plant_lock(out / "paper", pid)
    assert main(["run", str(PAPER), "--out", str(out), *SHORT]) == 0
    err = capsys.readouterr().err
    assert f"note: {out / 'paper'}: took over a stale lock of pid {pid}" in err
    assert (out / "paper" / "afb" / "metrics.json").is_file() and not (out / "paper" / ".pantilt.lock").exists()


def test_two_concurrent_runs_on_one_out_the_second_is_exit_2(tmp_path, capsys):
    out = tmp_path / "out"
    first = subprocess.Popen([sys.executable, "-m", "pantilt_mj.cli", "run", str(PAPER), "--out", str(out),
                              "--duration", "60", "--engine", "python", "--no-record"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        lock = out / "paper" / ".pantilt.lock"
        import time

        deadline = time.monotonic() + 120
        while not lock.exists() and first.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        assert lock.exists(), first.stderr.read() if first.poll() is not None else "no lock"
        assert main(["run", str(PAPER), "--out", str(out), "--force", *SHORT]) == 2
        assert f"in use by pid {first.pid}" in _one_line(capsys)
    finally:
        first.kill()
        first.wait()
    assert not (out / "paper" / "afb" / "metrics.json").exists()  # the refused one wrote nothing either


# -- 4. code runs only when asked ---------------------------------------------------------------------

BOOM = '''import pathlib
pathlib.Path(__file__).with_name("IMPORTED").write_text("ran")


class C:
    reads_acceleration = False

    def __init__(self, ctx):
        self.n = ctx.n

    def reset(self):
        pass

    def step(self, k, est, des):
        import numpy as np
        return np.zeros(self.n)
'''


def _user_scenario(folder: Path, kind: str = "boom:C") -> Path:
    (folder / "boom.py").write_text(BOOM)
    f = folder / "mine.toml"
    f.write_text(f'[variants.mine]\nlabel = "mine"\n\n[controller]\nkind = "{kind}"\n\n'
                 '[simulation]\nduration = 0.05\n')
    return f


def test_validate_locates_a_users_module_without_importing_it(tmp_path, capsys):
    f = _user_scenario(tmp_path)
    assert main(["validate", str(f)]) == 0
    assert not (tmp_path / "IMPORTED").exists()
    assert main(["validate", "--import", str(f)]) == 0  # asked: now it runs
    assert (tmp_path / "IMPORTED").read_text() == "ran"


def test_validate_of_an_installed_modules_name_does_not_import_it(tmp_path, capsys, monkeypatch):
    monkeypatch.delitem(sys.modules, "this", raising=False)
    f = _user_scenario(tmp_path, "this:x")
    assert main(["validate", str(f)]) == 0
    assert "this" not in sys.modules and "Zen of Python" not in capsys.readouterr().out


def test_validate_of_a_missing_module_is_one_line(tmp_path, capsys):
    f = _user_scenario(tmp_path, "nosuch.mod:C")
    assert main(["validate", str(f)]) == 2
    assert "controller.kind: no module 'nosuch.mod'" in _one_line(capsys)


def test_a_refused_compare_imports_nothing(tmp_path, capsys):
    f = _user_scenario(tmp_path)
    out = tmp_path / "out"
    (out / "mine").mkdir(parents=True)
    (out / "mine" / "compare.json").write_text("{}")  # results exist, no --force
    assert main(["compare", str(f), "--out", str(out), "--no-record", "--no-progress"]) == 2
    assert "exists (use --force" in _one_line(capsys)
    assert not (tmp_path / "IMPORTED").exists()
