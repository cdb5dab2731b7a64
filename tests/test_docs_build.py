"""docs/build.py: every quoted block has a command, the light blocks match what their commands print
on this commit, and an edited figure is caught."""
import importlib.util
import shutil
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
spec = importlib.util.spec_from_file_location("docs_build", ROOT / "docs" / "build.py")
build = importlib.util.module_from_spec(spec)
sys.modules["docs_build"] = build
spec.loader.exec_module(build)


def _copy_docs(tmp_path: Path) -> Path:
    for f in build.doc_files(ROOT):
        dst = tmp_path / f.relative_to(ROOT)
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(f, dst)
    return tmp_path


def test_every_marker_has_a_command_and_every_command_a_marker(capsys):
    assert build.main(["--list"]) == 0, capsys.readouterr().err
    assert set(build.markers(ROOT)) == set(build.BLOCKS)


@pytest.mark.slow
def test_the_light_blocks_match_their_commands(capsys):
    code = build.main(["--check", "--light"])
    assert code == 0, capsys.readouterr().out


@pytest.mark.slow
def test_an_edited_figure_fails_the_check(tmp_path, capsys):
    root = _copy_docs(tmp_path)
    name = "plant"  # the quickest light block
    assert build.BLOCKS[name].light
    f = build.markers(root)[name][0]
    text = f.read_text()
    m = next(m for m in build.MARK.finditer(text) if m.group("name") == name)
    body = m.group("body")
    i = next(k for k, ch in enumerate(body) if ch.isdigit())
    edited = body[:i] + str((int(body[i]) + 1) % 10) + body[i + 1:]
    f.write_text(text[:m.start("body")] + edited + text[m.end("body"):])
    assert build.main(["--check", "--only", name, "--root", str(root)]) == 1
    assert "as the commands print it now" in capsys.readouterr().out
    assert build.main(["--only", name, "--root", str(root)]) == 0  # a build repairs it
    assert build.main(["--check", "--only", name, "--root", str(root)]) == 0


def test_a_marker_without_a_command_is_an_error(tmp_path, capsys):
    root = _copy_docs(tmp_path)
    (root / "docs" / "extra.md").write_text("<!-- build:nobody -->\n42\n<!-- /build:nobody -->\n")
    assert build.main(["--list", "--root", str(root)]) == 2
    assert "'nobody'" in capsys.readouterr().err


@pytest.mark.slow
def test_every_block_matches_its_command(capsys):
    """The heavy blocks too (full-length runs): what `python docs/build.py --check` does by hand."""
    assert build.main(["--check"]) == 0, capsys.readouterr().out
