"""The package's architecture, checked: layers import only layers below them, and nothing imports in a cycle.

The layer order is written once, here (pantilt_mj/README.md explains it). A module at the package root
belongs to the layer named for it in ``ROOT_MODULES``; a subpackage's modules to the subpackage's layer.
Imports inside ``if TYPE_CHECKING:`` blocks count too: a type hint that needs an upward import is a
design smell as much as a call.
"""
from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "pantilt_mj"

#: lowest first; a module may import its own layer and any layer before it
LAYERS = ["ground", "plant", "sensing", "control", "sim", "scenario", "output", "runner", "analysis", "sweep",
          "experiments",
          "cli"]
ROOT_MODULES = {"__init__": "ground", "trajectory": "ground", "errors": "ground", "library": "ground",
                "kernel_cache": "ground", "names": "ground", "reading": "ground", "bounds": "ground",
                "runner": "runner"}


def _module_name(path: Path) -> str:
    rel = path.relative_to(PKG.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _layer(mod: str) -> str:
    parts = mod.split(".")[1:]
    if not parts:
        return "ground"
    if len(parts) == 1 and parts[0] in ROOT_MODULES:
        return ROOT_MODULES[parts[0]]
    if parts[0] in LAYERS:
        return parts[0]
    raise AssertionError(f"{mod}: no layer (add it to a subpackage or to ROOT_MODULES)")


def _imports(path: Path) -> set[str]:
    """Every pantilt_mj module that ``path`` imports (relative imports resolved; ``from X import y`` counts
    as X.y when that is a module, else X)."""
    mod = _module_name(path)
    pkg = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if not target.startswith("pantilt_mj"):
                continue
            for a in node.names:
                sub = f"{target}.{a.name}"
                out.add(sub if _is_module(sub) else target)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name.startswith("pantilt_mj"))
    out.discard(mod)
    return out


def _is_module(dotted: str) -> bool:
    p = PKG.parent.joinpath(*dotted.split("."))
    return p.with_suffix(".py").is_file() or (p / "__init__.py").is_file()


def _graph() -> dict[str, set[str]]:
    return {_module_name(p): _imports(p) for p in sorted(PKG.rglob("*.py")) if "__pycache__" not in p.parts}


def test_every_module_belongs_to_a_layer():
    for mod in _graph():
        _layer(mod)


def _upward(graph: dict[str, set[str]]) -> list[str]:
    rank = {name: i for i, name in enumerate(LAYERS)}
    return [f"{mod} ({_layer(mod)}) imports {dep} ({_layer(dep)})"
            for mod, deps in graph.items() for dep in sorted(deps)
            if rank[_layer(dep)] > rank[_layer(mod)]]


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    # a package's __init__ re-exporting its own modules is not a cycle with them
    g = {m: {d for d in deps if not m.startswith(d + ".") and d != "pantilt_mj"} for m, deps in graph.items()}
    state: dict[str, int] = {}
    found: list[list[str]] = []

    def visit(m: str, stack: list[str]) -> None:
        state[m] = 1
        for d in sorted(g.get(m, ())):
            if state.get(d) == 1:
                found.append(stack[stack.index(d):] + [d])
            elif d not in state:
                visit(d, stack + [d])
        state[m] = 2

    for m in sorted(g):
        if m not in state:
            visit(m, [m])
    return found


def test_no_module_imports_a_higher_layer():
    upward = _upward(_graph())
    assert not upward, "upward imports:\n" + "\n".join(upward)


def test_no_import_cycles():
    cycles = _cycles(_graph())
    assert not cycles, "import cycles:\n" + "\n".join(" -> ".join(c) for c in cycles)


def test_the_checks_can_fail():
    """A sensing module importing the simulation, and two modules importing each other, are reported."""
    g = {"pantilt_mj.sensing.encoder": {"pantilt_mj.sim.loop"}, "pantilt_mj.sim.loop": {"pantilt_mj.sim.engine"},
         "pantilt_mj.sim.engine": {"pantilt_mj.sim.loop"}}
    assert _upward(g) == ["pantilt_mj.sensing.encoder (sensing) imports pantilt_mj.sim.loop (sim)"]
    assert _cycles(g) == [["pantilt_mj.sim.loop", "pantilt_mj.sim.engine", "pantilt_mj.sim.loop"]]


#: every name the docs and examples tell users to import
DOCUMENTED = {
    "pantilt_mj.control": ["ControllerContext", "UserController", "KINDS"],
    "pantilt_mj.scenario": ["load_scenario", "Scenario", "Variant", "Controller", "scenario_from_dict"],
    "pantilt_mj.runner": ["run_variant", "build_loop", "compare_summary"],
    "pantilt_mj.output.recording": ["Recorder", "write_recording"],
    "pantilt_mj.sensing.estimators": ["estimator_report", "format_report"],
    "pantilt_mj.sensing.encoder": ["EncoderConfig"],
    "pantilt_mj.cli": ["main"],
}


@pytest.mark.parametrize("module", sorted(DOCUMENTED))
def test_documented_names_import(module):
    m = importlib.import_module(module)
    for name in DOCUMENTED[module]:
        assert hasattr(m, name), f"{module}.{name}"


def test_docs_import_only_documented_names():
    """Every ``from pantilt_mj... import`` line in README, docs/ and examples/ names something that exists."""
    root = PKG.parent
    files = [root / "README.md", *root.glob("docs/*.md"), *root.glob("docs/*.py"), *root.glob("examples/*.py")]
    bad = []
    for f in files:
        for line in f.read_text(encoding="utf-8").splitlines():
            s = line.strip().lstrip("$ ").strip()
            if s.startswith("from pantilt_mj") and " import " in s:
                mod, names = s[5:].split(" import ", 1)
                try:
                    m = importlib.import_module(mod.strip())
                except ImportError as exc:
                    bad.append(f"{f.name}: {s} ({exc})")
                    continue
                for n in names.strip("() ").split(","):
                    n = n.split(" as ")[0].strip().rstrip(";")
                    if n.split(";")[0] and not hasattr(m, n.split(";")[0].strip()):
                        bad.append(f"{f.name}: {mod.strip()}.{n}")
    assert not bad, "\n".join(bad)


def test_the_wheel_lists_every_subpackage() -> None:
    """pyproject.toml names the packages a wheel holds one by one: a subpackage missing there is missing
    from an installed pantilt-mj (`.ci/run`'s wheel check found output.recording absent)."""
    import tomllib

    root = Path(__file__).resolve().parent.parent
    listed = set(tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    here = {".".join(p.parent.relative_to(root).parts) for p in (root / "pantilt_mj").rglob("__init__.py")
            if "__pycache__" not in p.parts}
    assert here <= listed, sorted(here - listed)
