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
    assert set(build.markers(ROOT)) == {m for n, b in build.BLOCKS.items() for m in b.names(n)}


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


def test_a_blocks_parts_and_files_come_from_its_one_run(tmp_path, monkeypatch):
    count = tmp_path / "runs"
    snippet = (f"import pathlib; open({str(count)!r}, 'a').write('x'); "
               "pathlib.Path('pic.png').write_bytes(b'picture'); print('one run')")
    block = build.Block(python=snippet, fence=False, post=lambda out, _tmp: out.upper(),
                        parts={"full": lambda out, tmp: f"{out}, {(tmp / 'pic.png').stat().st_size} bytes"},
                        files=(("pic.png", "docs/pic.png"),))
    monkeypatch.setitem(build.BLOCKS, "demo", block)
    root = tmp_path / "root"
    (root / "docs").mkdir(parents=True)
    (root / "README.md").write_text("<!-- build:demo -->\nold\n<!-- /build:demo -->\n")
    (root / "docs" / "demo.md").write_text("<!-- build:demo.full -->\n<!-- /build:demo.full -->\n")
    assert build.build(root, ["demo"], check=True) == 1 and not (root / "docs" / "pic.png").exists()
    assert build.build(root, ["demo"], check=False) == 0
    assert count.read_text() == "xx"  # one run per build, for the block and its part
    assert "\nONE RUN\n" in (root / "README.md").read_text()
    assert "\none run, 7 bytes\n" in (root / "docs" / "demo.md").read_text()
    assert (root / "docs" / "pic.png").read_bytes() == b"picture"
    assert build.build(root, ["demo"], check=True) == 0


def test_a_missing_part_marker_is_an_error(tmp_path, capsys):
    root = _copy_docs(tmp_path)
    f = root / "docs" / "leaderboard.md"
    f.write_text(build.MARK.sub("", f.read_text()))
    assert build.main(["--list", "--root", str(root)]) == 2
    assert "BLOCKS['leaderboard'] has no marker 'leaderboard.full'" in capsys.readouterr().err
