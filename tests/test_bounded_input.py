"""Input files are read bounded, and errors never quote a file that is no TOML file (issue: safe under attack,
bounded reading and errors that do not echo): each case named after the attack."""

from __future__ import annotations

import os

import pytest

from pantilt_mj.cli.app import main
from pantilt_mj.reading import MAX_INPUT_BYTES, read_text
from pantilt_mj.errors import UserError


@pytest.mark.parametrize("argv, says", [
    (["validate", "/dev/zero"], "/dev/zero: a character device, not a scenario file"),
    (["run", "/dev/zero"], "/dev/zero: a character device, not a scenario file"),
    (["sweep", "/dev/zero"], "/dev/zero: a character device, not a sweep file"),
    (["plot", "/dev/zero", "x.png"], "/dev/zero: a character device, not a compare.json"),
])
def test_a_device_named_as_an_input_is_one_line_exit_2(argv, says, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"error: {says}"


def test_a_folder_a_fifo_and_an_oversized_file_are_refused_before_reading(tmp_path):
    os.mkfifo(tmp_path / "fifo")
    (tmp_path / "dir.toml").mkdir()
    big = tmp_path / "big.toml"
    with open(big, "wb") as f:
        f.truncate(MAX_INPUT_BYTES + 1)  # sparse: no disk used
    for p, says in ((tmp_path / "fifo", "a pipe"), (tmp_path / "dir.toml", "a folder"),
                    (big, "more than a scenario file may hold")):
        with pytest.raises(UserError, match=says):
            read_text(p, "scenario file")


def test_extends_naming_a_file_that_is_no_toml_does_not_echo_it(tmp_path, capsys):
    secret = tmp_path / "environ"
    secret.write_text("TOKEN=s3cr3t-value\nOTHER=1\n")
    f = tmp_path / "a.toml"
    f.write_text(f'extends = "{secret}"\n')
    assert main(["validate", str(f)]) == 2
    err = capsys.readouterr().err
    assert "s3cr3t" not in err and "TOKEN" not in err and "line 1, column" in err and str(secret) in err
    f.write_text('extends = "/proc/self/environ"\n')
    assert main(["validate", str(f)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "environ" in err and "PATH=" not in err and " in '" not in err


def test_a_toml_files_own_syntax_error_still_quotes_its_line(tmp_path, capsys):
    f = tmp_path / "a.toml"
    f.write_text('description = "x"\nname = oops\n')
    assert main(["validate", str(f)]) == 2
    assert "in 'name = oops'" in capsys.readouterr().err
