"""scenarios/README.md is generated from the schema: the committed file must be the generator's output."""

import dataclasses
import re
import subprocess
import sys
import typing
from pathlib import Path

import pytest
from pydantic import BaseModel, Field
from pydantic_core import PydanticUndefined

from pantilt_mj.control.hybrid import LawConfig
from pantilt_mj.plant.model import load_model
from pantilt_mj.scenario import schema
from pantilt_mj.scenario.docs import render
from pantilt_mj.scenario.schema import Scenario, format_default
from pantilt_mj.sensing.encoder import EncoderConfig
from pantilt_mj.sensing.observer import ObserverConfig
from pantilt_mj.sim import events

ROOT = Path(__file__).resolve().parent.parent


def test_committed_readme_is_the_generators_output():
    committed = (ROOT / "scenarios" / "README.md").read_text(encoding="utf-8")
    assert committed == render(), "regenerate: python -m pantilt_mj.scenario.docs > scenarios/README.md"


@pytest.mark.slow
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


# -- documented defaults: each "(default X)" of a scenario key is the default its code uses ------------------------

_DOCUMENTED = re.compile(r"(?:\(|; )default (?P<value>[^;:)]+)")
_LITERAL = re.compile(r"[\w.+-]+(, [\w.+-]+)*")  # a value ("20, 14", "true", "0.01"), not a rule ("Kd·Gamma1")


def _default_mismatches(section: type[BaseModel], config: type | dict | None) -> list[str]:
    """Each key of ``section`` whose documented literal default is not its default in the code: the dataclass
    ``config``'s field of the same name when it has one (the key is None in the schema: the config decides;
    ``config`` may also be a dict of defaults), else the schema's own default. A ``config`` field the section
    has with a value default must be documented."""
    if config is None or isinstance(config, dict):
        defaults = dict(config or {})
    else:
        defaults = {f.name: f.default for f in dataclasses.fields(config)}
    bad = []
    for name, f in section.model_fields.items():
        m = _DOCUMENTED.search(f.description or "")
        truth = defaults.get(name, f.default)
        if truth in (None, PydanticUndefined):
            continue  # the default is a rule ("Kd·Gamma1"), a path or "unbounded": nothing typed to compare
        if m is None:
            if name in defaults:
                bad.append(f"{section.__name__}.{name}: no documented default (the code's: {format_default(truth)})")
            continue
        documented = m["value"].strip()
        if _LITERAL.fullmatch(documented) and documented != format_default(truth):
            bad.append(f"{section.__name__}.{name}: documented {documented}, the code's {format_default(truth)}")
    return bad


def _shipped_model() -> dict[str, object]:
    """The [plant] solver keys' defaults: the shipped MJCF's values (models/README.md)."""
    m = load_model(None)
    return {"timestep": m.opt.timestep, "noslip_iterations": m.opt.noslip_iterations,
            "solreffriction": tuple(m.dof_solref[0]), "solimpfriction": tuple(m.dof_solimp[0])}


SECTIONS = [(schema.Simulation, None), (schema.Plant, _shipped_model()), (schema.Encoder, EncoderConfig),
            (schema.Observer, ObserverConfig), (schema.Controller, LawConfig), (schema.Compare, None)]


@pytest.mark.parametrize("section,config", SECTIONS, ids=[s.__name__ for s, _ in SECTIONS])
def test_documented_defaults_are_the_codes(section, config):
    assert _default_mismatches(section, config) == []


def test_a_documented_default_that_differs_is_caught():
    """The check can fail: a hand-typed wrong default, and a config default left undocumented."""
    class Encoder(schema._Section):
        counts_per_rev: int | None = Field(None, description="counts per revolution (default 4096)")
        latency_samples: int | None = Field(None, description="delay, control ticks")
        noise_counts: float | None = Field(None, description="std of the noise, counts (default 0)")

    class Simulation(schema._Section):
        seed: int = Field(3, description="seed (default 0)")

    assert _default_mismatches(Encoder, EncoderConfig) == [
        "Encoder.counts_per_rev: documented 4096, the code's 16384",
        "Encoder.latency_samples: no documented default (the code's: 0)"]
    assert _default_mismatches(Simulation, None) == ["Simulation.seed: documented 0, the code's 3"]
