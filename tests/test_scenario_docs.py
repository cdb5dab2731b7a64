"""scenarios/README.md is generated from the schema: the committed file must be the generator's output."""

import subprocess
import sys
import typing
from pathlib import Path

from pydantic import BaseModel

from pantilt_mj.sim import events
from pantilt_mj.scenario.schema import Scenario
from pantilt_mj.scenario.docs import render

ROOT = Path(__file__).resolve().parent.parent


def test_committed_readme_is_the_generators_output():
    committed = (ROOT / "scenarios" / "README.md").read_text(encoding="utf-8")
    assert committed == render(), "regenerate: python -m pantilt_mj.scenario.docs > scenarios/README.md"


def test_module_entry_point_prints_the_same():
    p = subprocess.run([sys.executable, "-m", "pantilt_mj.scenario.docs"], capture_output=True, text=True, cwd=ROOT)
    assert p.returncode == 0 and p.stdout == render()


def _models(model: type[BaseModel], seen: set) -> None:
    if model in seen:
        return
    seen.add(model)
    for f in model.model_fields.values():
        for a in [f.annotation, *typing.get_args(f.annotation)]:
            for b in [a, *typing.get_args(a)]:
                if isinstance(b, type) and issubclass(b, BaseModel):
                    _models(b, seen)


def test_every_key_is_documented():
    seen: set = set()
    _models(Scenario, seen)
    seen.update(events.EVENT_CLASSES)
    def documented(f) -> bool:  # noqa: ANN001
        a = f.annotation
        return bool(f.description) or (isinstance(a, type) and issubclass(a, BaseModel) and bool(a.__doc__))

    missing = [f"{m.__name__}.{k}" for m in seen for k, f in m.model_fields.items()
               if not documented(f) and not f.exclude and k != "kind"]
    assert not missing, missing


def test_every_event_kind_and_library_file_is_in_the_readme():
    text = render()
    for kind in events.EVENT_KINDS:
        assert f'### `kind = "{kind}"`' in text
    for p in (ROOT / "scenarios").glob("*.toml"):
        assert f"[`{p.name}`]" in text
        assert p.read_text(encoding="utf-8").startswith("# "), f"{p.name}: purpose comment on line 1"


def test_the_readmes_example_validates_and_uses_every_section(tmp_path, capsys):
    from pantilt_mj.cli.app import main
    from pantilt_mj.scenario.docs import EXAMPLE

    f = tmp_path / "example.toml"
    f.write_text(EXAMPLE, encoding="utf-8")
    assert main(["validate", str(f)]) == 0, capsys.readouterr().err
    for section in ("[simulation]", "[plant]", "[trajectory]", "[encoder]", "[controller]", "[variants.",
                    "[[events]]", "[expect]", "[[expect.checks]]"):
        assert section in EXAMPLE
    assert render().index("## A complete example") < render().index("## The library")
