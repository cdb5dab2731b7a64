"""The leaderboard's folders and a sweep store's rows follow no link under --out (issue: safe under attack, second
pass): a planted link at each name is refused before anything is written, and nothing outside is touched."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from pantilt_mj.cli.app import main

ROOT = Path(__file__).resolve().parents[1]
BOARD = ["leaderboard", "--scenarios", "paper", "--controllers", "pd,afb", "--seeds", "1", "--duration", "0.3",
         "--workers", "1", "--no-progress"]


def _snapshot(folder: Path) -> dict[str, tuple[int, float] | None]:
    """Every file's size and mtime, every folder's name (a lock taken and dropped in it moves its mtime)."""
    return {str(p.relative_to(folder)): (p.stat().st_size, p.stat().st_mtime) if p.is_file() else None
            for p in folder.rglob("*")}


@pytest.mark.parametrize("planted", ["scenarios", "sweeps", "stores", "stores/paper", "stores/paper/rows"])
def test_a_link_under_the_leaderboards_out_is_refused_before_anything_is_written(planted, tmp_path, capsys):
    out, victim = tmp_path / "O", tmp_path / "X"
    victim.mkdir()
    (victim / "keep.txt").write_text("mine\n")
    link = out / planted
    link.parent.mkdir(parents=True)
    link.symlink_to(victim)
    before = _snapshot(victim)
    assert main([*BOARD, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "is a symbolic link" in err and "refused" in err
    assert _snapshot(victim) == before
    assert sorted(p.name for p in out.iterdir()) == [planted.split("/")[0]]  # nothing else made under --out


@pytest.mark.slow
def test_sweep_repair_through_a_linked_rows_folder_is_refused(tmp_path, capsys):
    short = tmp_path / "short.toml"
    short.write_text(f'extends = "{ROOT / "scenarios" / "paper.toml"}"\nname = "short"\n'
                     "[simulation]\nduration = 0.3\n")
    sweep = tmp_path / "s.toml"
    sweep.write_text('base = "short.toml"\nvariants = ["afb", "no_afb"]\nseeds = 1\n')
    store = tmp_path / "store"
    assert main(["sweep", str(sweep), "--out", str(store), "--workers", "1", "--no-progress"]) == 0
    victim = tmp_path / "X"
    os.replace(store / "rows", victim)
    (victim / "junk.parquet").write_bytes(b"not parquet")  # would be 'damaged' and moved by a repair
    (store / "rows").symlink_to(victim)
    before = _snapshot(victim)
    capsys.readouterr()
    assert main(["sweep", str(sweep), "--out", str(store), "--resume", "--repair", "--workers", "1",
                 "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "rows" in err and "is a symbolic link" in err
    assert _snapshot(victim) == before and not (store / "damaged").exists()


@pytest.mark.parametrize("command, planted, flags", [
    ("run", "paper/afb/metrics.partial.json", ["--no-record"]),
    ("run", "paper/afb/record.partial.arrow", ["--no-record", "--record-file"]),
    ("compare", "paper/compare.partial.json", ["--no-record"]),
    ("compare", "paper/afb/metrics.partial.json", ["--no-record"]),
])
def test_a_planted_folder_at_a_partial_name_is_refused_before_any_run_even_with_force(command, planted, flags,
                                                                                      tmp_path, capsys):
    """Where a Ctrl-C would leave a partial file: a folder planted there made a --force run end in exit 4 with
    old and new results mixed; now it is refused before the run, and the old results stand."""
    out = tmp_path / "O"
    argv = [command, "paper", "--duration", "0.2", "--out", str(out), "--no-progress", *flags]
    assert main(argv) == 0
    (out / planted / "x").mkdir(parents=True)
    before = _snapshot(out)
    capsys.readouterr()
    assert main([*argv, "--force"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and planted in err and "refused" in err
    assert _snapshot(out) == before
