"""Scenarios that extend: ``extends = "paper"`` at the top of a scenario file, merged key by key.

:func:`read_table` reads a scenario file into its TOML table; where the file says ``extends = NAME`` (a
file beside it, a relative path, or a shipped scenario's name, ``pantilt_mj.library``), the table of the file
it extends (itself possibly extending another) is read first and this file's table merged onto it:

* tables merge key by key, recursively: ``[simulation] duration = 3`` changes the duration only, and
  ``[variants.X]`` adds the variant X or changes the keys it sets of an inherited one;
* a value that is not a table (a number, a string, a list, an array of tables such as ``[[events]]``)
  replaces the inherited one;
* ``[expect]`` is inherited unless the file has its own, which replaces it whole;
* ``name`` is not inherited (the default is the file's stem, so results do not land in the parent's folder);
* ``variants_only = ["afb", "mine"]`` keeps only those variants, in that order; the inherited ``[expect]``
  then drops its statuses and checks of the variants left out, and an inherited ``compare.baseline`` or
  ``[attribution]`` that names one is an error;
* a relative ``plant.model`` or ``nominal.model`` is resolved beside the file that set it.

Every key's origin (the file that set it) is kept (:attr:`Table.origins`), so an error names the file that
set the bad key, and a user's controller module is looked for beside the file that named it.
"""

from __future__ import annotations

import copy
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import ScenarioError, UserError
from ..reading import read_text

__all__ = ["Table", "read_table", "toml_error", "origin_of", "merged_toml"]

MAX_DEPTH = 16  # a chain of extends longer than this is almost surely a mistake


@dataclass
class Table:
    """A scenario file's table after ``extends`` (the file's own when it extends nothing).

    ``text``: the file's text, followed by each file it extends (a ``# extends:`` line before each), so a hash
    of it changes when any of them does; ``origins``: dotted key → the file that set it; ``files``: the file
    and those it extends, in that order.
    """

    raw: dict
    text: str
    origins: dict[str, Path] = field(default_factory=dict)
    files: list[Path] = field(default_factory=list)


def _is_toml(path: Path) -> bool:
    """Whether ``path`` (links followed) is a .toml file: only then may an error quote one of its lines."""
    try:
        return Path(path).resolve().suffix == ".toml"
    except OSError:
        return False


def toml_error(msg: str, text: str, echo: bool = True) -> str:
    """tomllib's message as ``line N, column M: reason (the line's text)``; without ``echo`` the line's text is
    left out (a file that is no TOML file, ``/proc/self/environ`` say, is never quoted into a log)."""
    m = re.search(r"\s*\(at line (\d+), column (\d+)\)$", msg) or re.search(r"\s*\(at end of document\)$", msg)
    if m is None:
        return f"TOML syntax error: {msg}"
    reason = msg[:m.start()]
    dup = re.match(r"Cannot declare \((.*)\) twice", reason)
    if dup:
        table = ".".join(p.strip().strip("'\"") for p in dup.group(1).split(",") if p.strip())
        reason = f"table [{table}] declared twice (or set before as a key)"
    if not m.groups():
        return f"TOML syntax error at the end of the file: {reason}"
    line, col = int(m.group(1)), int(m.group(2))
    lines = text.splitlines()
    shown = lines[line - 1].strip() if echo and 0 < line <= len(lines) else ""
    return f"line {line}, column {col}: TOML syntax error: {reason}" + (f" in {shown!r}" if shown else "")


def _read(path: Path) -> tuple[dict, str]:
    try:
        text = read_text(path, "scenario file")
    except FileNotFoundError:
        raise ScenarioError(f"{path}: scenario file not found") from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{path}: cannot read: {exc}") from None
    except UserError as exc:
        raise ScenarioError(str(exc)) from None
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: {toml_error(str(exc), text, echo=_is_toml(path))}") from None
    if not raw:
        raise ScenarioError(f"{path}: empty scenario (no keys); to run the defaults say so, e.g. "
                            "description = \"the paper's experiment\"")
    return raw, text


def _keys(node: object, prefix: str = "") -> list[str]:
    """Every dotted key of a table, tables included."""
    out: list[str] = []
    if isinstance(node, dict):
        for k, v in node.items():
            key = f"{prefix}{k}"
            out.append(key)
            out += _keys(v, key + ".")
    return out


def _parent(path: Path, ext: object) -> Path:
    """The file ``extends = ext`` in ``path`` names: beside ``path`` first, else a shipped scenario."""
    from ..library import nested_scenarios, shipped_scenarios

    if not isinstance(ext, str) or not ext:
        raise ScenarioError(f"{path}: extends: must be a shipped scenario's name or a path relative to this "
                            f"file, got {ext!r}")
    near = path.parent / ext
    for f in (near, near.with_name(near.name + ".toml")):
        if f.is_file():
            return f.resolve()
    lib = {**shipped_scenarios(), **nested_scenarios()}
    name = ext.removesuffix(".toml")
    if name in lib:
        return lib[name].resolve()
    raise ScenarioError(f"{path}: extends: no file {near} and no shipped scenario of that name "
                        f"(pantilt-mj -h lists the shipped ones), got {ext!r}")


def _merge(base: dict, top: dict) -> dict:
    """``top`` onto ``base``, key by key; a value that is not a table on either side replaces."""
    out = copy.deepcopy(base)
    for k, v in top.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def _mentions(metric: str, names: set[str]) -> bool:
    """Whether an ``[[expect.checks]]`` metric is about one of the variants ``names``."""
    parts = metric.split(".")
    return len(parts) > 1 and parts[0] in ("variants", "ratios") and parts[1] in names


def _only(path: Path, raw: dict, only: object, inherited_expect: bool) -> dict:
    """``variants_only``: the variants kept, in order; an inherited ``[expect]`` loses the others'."""
    variants = raw.get("variants", {})
    if not (isinstance(only, list) and only and all(isinstance(v, str) for v in only)):
        raise ScenarioError(f"{path}: variants_only: must be a non-empty list of variant names, got {only!r}")
    missing = [v for v in only if v not in variants]
    if missing:
        raise ScenarioError(f"{path}: variants_only: no such variant (has {', '.join(variants)}), got {missing[0]!r}")
    gone = set(variants) - set(only)
    raw["variants"] = {v: variants[v] for v in only}
    expect = raw.get("expect")
    if inherited_expect and isinstance(expect, dict):
        if isinstance(expect.get("status"), dict):
            expect["status"] = {k: s for k, s in expect["status"].items() if k not in gone}
        if isinstance(expect.get("checks"), list):
            expect["checks"] = [c for c in expect["checks"]
                                if not (isinstance(c, dict) and _mentions(str(c.get("metric", "")), gone))]
    return raw


def read_table(path: str | Path, _chain: tuple[Path, ...] = ()) -> Table:
    """The table of the scenario file ``path`` with what it extends merged in (module docstring)."""
    path = Path(path)
    raw, text = _read(path)
    ext = raw.pop("extends", None)
    only = raw.pop("variants_only", None)
    own = {k: path for k in _keys(raw)}
    if ext is None:
        if only is not None:
            raw = _only(path, raw, only, inherited_expect=False)
        return Table(raw, text, own, [path])
    parent = _parent(path, ext)
    chain = (*_chain, path.resolve())
    if parent in chain:
        raise ScenarioError(f"{path}: extends: {ext!r} leads back to {parent} (a cycle)")
    if len(chain) >= MAX_DEPTH:
        raise ScenarioError(f"{path}: extends: more than {MAX_DEPTH} files deep")
    base = read_table(parent, chain)
    inherited = copy.deepcopy(base.raw)
    inherited.pop("name", None)
    for section in ("plant", "nominal"):  # MJCF paths, relative to the file that set them
        model = inherited.get(section, {}).get("model") if isinstance(inherited.get(section), dict) else None
        if isinstance(model, str) and not Path(model).is_absolute():
            where = base.origins.get(f"{section}.model", parent).parent
            inherited[section]["model"] = str((where / model).resolve())
    origins = {k: f for k, f in base.origins.items() if k != "name" and not k.startswith("name.")}
    if "expect" in raw:
        inherited.pop("expect", None)
        origins = {k: f for k, f in origins.items() if k != "expect" and not k.startswith("expect.")}
    merged = _merge(inherited, raw)
    origins.update(own)
    if only is not None:
        merged = _only(path, merged, only, inherited_expect="expect" not in raw)
        origins = {k: f for k, f in origins.items()
                   if not (k.startswith("variants.") and k.split(".")[1] not in merged["variants"])}
    return Table(merged, f"{text}\n# extends: {parent}\n{base.text}", origins, [path, *base.files])


def origin_of(origins: dict[str, Path], key: str, default: Path) -> Path:
    """The file that set ``key`` (or the nearest table above it that a file set); ``default`` when none did."""
    parts = key.split(".")
    for i in range(len(parts), 0, -1):
        f = origins.get(".".join(parts[:i]))
        if f is not None:
            return f
    return default


def merged_toml(raw: dict) -> str:
    """A merged scenario table as TOML text (what ``validate --merged`` prints)."""
    import tomli_w

    return tomli_w.dumps(raw)
