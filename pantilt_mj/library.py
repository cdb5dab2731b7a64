"""The files that ship with the package: the pan-tilt model, the scenario library and the sweeps.

In a source checkout they are ``models/``, ``scenarios/`` and ``sweeps/`` at the repository's top
level; an installed package (``pip install .``, a wheel) carries the same folders as the
resource packages ``pantilt_mj.models``, ``pantilt_mj.scenarios`` and ``pantilt_mj.sweeps`` (pyproject's
``package-dir`` maps them, nothing is copied or moved). Both are found with
:mod:`importlib.resources`, which covers editable installs and wheels alike.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from .errors import ScenarioError, UserError
from .names import shown

__all__ = ["model_file", "scenario_dir", "shipped_scenarios", "nested_scenarios", "resolve_scenario", "sweep_dir",
           "shipped_sweeps", "resolve_sweep"]


def _shipped(package: str, checkout_folder: str, name: str) -> Path:
    """The file ``name`` of resource package ``package``, else of the checkout's top-level folder.

    (A setuptools editable install maps the folders but cannot import data-only
    packages; the checkout is then where they are.)
    """
    try:
        found = Path(str(resources.files(package).joinpath(name)))
        if found.exists():
            return found
    except (ModuleNotFoundError, TypeError):
        pass
    return Path(__file__).resolve().parent.parent / checkout_folder / name


def model_file() -> Path:
    """The default MJCF, ``models/pan_tilt.xml``."""
    return _shipped("pantilt_mj.models", "models", "pan_tilt.xml")


def scenario_dir() -> Path:
    """The shipped scenario library, ``scenarios/``."""
    return _shipped("pantilt_mj.scenarios", "scenarios", "paper.toml").parent


def shipped_scenarios() -> dict[str, Path]:
    """Name (file stem) → path of every shipped scenario file at the library's top level, sorted by name."""
    return {p.stem: p for p in sorted(scenario_dir().glob("*.toml"))}


def nested_scenarios() -> dict[str, Path]:
    """``FOLDER/NAME`` → path of every shipped scenario in a folder of the library (``when/sine_6hz``,
    ``tuned/contest``, ``long/soak``), sorted."""
    top = scenario_dir()
    return {p.relative_to(top).with_suffix("").as_posix(): p for p in sorted(top.glob("*/*.toml"))}


def sweep_dir() -> Path:
    """The shipped sweeps, ``sweeps/``."""
    return _shipped("pantilt_mj.sweeps", "sweeps", "seeds.toml").parent


def shipped_sweeps() -> dict[str, Path]:
    """Name (file stem) → path of every shipped sweep file, sorted by name."""
    return {p.stem: p for p in sorted(sweep_dir().glob("*.toml"))}


def _names_line(name: str, names: list[str], width: int) -> str:
    """The shipped names closest to ``name`` (all of them when they fit in ``width`` characters), and how many
    others there are."""
    import difflib

    if len(", ".join(names)) <= width:
        return ", ".join(names)
    close = difflib.get_close_matches(name, names, n=3, cutoff=0.5)
    picked = close or names[:3]
    return ", ".join(picked) + f" and {len(names) - len(picked)} more: pantilt-mj -h lists them"


def _resolve(arg: str | Path, lib: dict[str, Path], what: str, error: type[UserError],
             nested: dict[str, Path] | None = None, width: int = 40) -> Path:
    """A path that exists wins; else a shipped name: ``NAME`` at the library's top level or, with ``nested``,
    ``FOLDER/NAME`` in one of its folders (``.toml`` optional); else a one-line ``error``."""
    p = Path(arg)
    try:
        there = p.exists()
    except OSError as exc:  # a name or a path too long for the file system
        raise error(f"{shown(str(arg), 80)}: cannot read the {what} file: {exc.strerror or exc}") from None
    name = str(arg).removesuffix(".toml")
    if there:
        return p
    if nested and name in nested:
        return nested[name]
    if len(p.parts) > 1:
        return p
    if name in lib:
        return lib[name]
    said = str(arg) if len(str(arg)) <= 60 else shown(str(arg), 60)
    raise error(f"{said}: {what} file not found, and no shipped {what} of that name "
                f"(shipped: {_names_line(name, [*lib, *(nested or {})], width) or 'none found'})")


def resolve_scenario(arg: str | Path) -> Path:
    """A scenario argument as a file: a path that exists wins; a bare name is looked up in the library.

    ``paper`` and ``paper.toml`` both name ``scenarios/paper.toml`` when no such file is in
    the working directory, and ``when/sine_6hz`` names ``scenarios/when/sine_6hz.toml`` (the library's
    folders: ``when/``, ``tuned/``, ``long/``). A miss is a one-line :class:`ScenarioError` naming some.
    """
    return _resolve(arg, shipped_scenarios(), "scenario", ScenarioError, nested_scenarios())


def resolve_sweep(arg: str | Path) -> Path:
    """A sweep argument as a file, as :func:`resolve_scenario` does it: ``seeds`` names ``sweeps/seeds.toml``
    when no such file is in the working directory; a miss is a one-line UserError listing the shipped ones."""
    return _resolve(arg, shipped_sweeps(), "sweep", UserError, width=120)  # a few: all of them
