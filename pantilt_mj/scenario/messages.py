"""Validation errors as one line: pydantic's (``key.path: reason, got VALUE``, an unknown key with the
closest known one) and tomllib's (``line N, column M: TOML syntax error: reason``)."""

from __future__ import annotations

import difflib
import re
import types
import typing

from pydantic import AliasChoices, BaseModel, ValidationError

from ..sim.events import EVENT_CLASSES, EVENT_KINDS

__all__ = ["format_error", "toml_error"]


_UNION_TAGS = ("list[", "dict[", "function-", "literal[", "constrained-")
# errors that only say "this alternative of a union does not fit"
_ALTERNATIVE = {"literal_error", "list_type", "dict_type", "float_type", "float_parsing", "int_type", "int_parsing",
                "string_type", "bool_type", "bool_parsing", "model_type"}


def _loc(e: dict) -> list[str]:
    parts = [str(x) for i, x in enumerate(e["loc"])
             if not (i > 0 and (str(x).startswith(_UNION_TAGS) or str(x) in ("float", "int", "str", "bool")))]
    if len(parts) >= 3 and parts[0] == "events" and parts[2] in EVENT_KINDS:
        del parts[2]  # the discriminated union's tag
    return parts


def _section_keys(raw_loc: tuple, root: type[BaseModel]) -> list[str]:
    """The keys allowed where an unknown key ``raw_loc`` was found (pydantic's error location below ``root``)."""
    model: type[BaseModel] | None = root
    item = False  # the next part is a table's name or a list's index, not a key
    for part in raw_loc[:-1]:
        if model is None:
            return []
        if str(part) in EVENT_KINDS:  # the discriminated union's tag: the event kind's table
            model = next(c for c in EVENT_CLASSES if typing.get_args(c.model_fields["kind"].annotation)[0] == part)
            continue
        if item or isinstance(part, int):
            item = False
            continue
        field = model.model_fields.get(str(part))
        if field is None:  # a union's alternative tag: stay
            continue
        types_ = _flatten_types(field.annotation)
        subs = [a for a in types_ if isinstance(a, type) and issubclass(a, BaseModel)]
        item = _is_table_of_tables(field.annotation)
        model = subs[0] if subs else None
    if model is None:
        return []
    keys = []
    for name, f in model.model_fields.items():
        if f.exclude:
            continue
        va = f.validation_alias
        keys += list(va.choices) if isinstance(va, AliasChoices) else [name]
    return [str(k) for k in keys]


def _is_table_of_tables(tp: object) -> bool:
    """``dict[str, Model]`` (or a union holding one): the next location part is a table's name."""
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        return any(_is_table_of_tables(a) for a in typing.get_args(tp))
    return origin is dict


def _flatten_types(tp: object) -> list[object]:
    args = typing.get_args(tp)
    if not args:
        return [tp]
    return [t for a in args for t in _flatten_types(a)]


def _did_you_mean(raw_loc: tuple, root: type[BaseModel]) -> str:
    keys = _section_keys(raw_loc, root)
    key = str(raw_loc[-1])
    close = difflib.get_close_matches(key, keys, n=1, cutoff=0.7)
    if close:
        return f" (did you mean {close[0]!r}?)"
    if len(raw_loc) == 1:  # a section's key at the top level, e.g. `durration = 3` above any [section]
        nested = {f"{sec}.{k}": k for sec in keys for k in _section_keys((sec, key), root)}
        close = difflib.get_close_matches(key, list(nested.values()), n=1, cutoff=0.7)
        if close:
            where = next(p for p, k in nested.items() if k == close[0])
            return f" (did you mean {where!r}, i.e. {close[0]!r} under [{where.split('.')[0]}]?)"
    return f" (known: {', '.join(keys)})" if keys else ""


def format_error(err: ValidationError, root: type[BaseModel]) -> str:
    """pydantic's first (most telling) error of a table validated as ``root``, as ``key.path: reason, got VALUE``."""
    errors = err.errors()
    # an unknown key first: a misspelt key is also reported as the right one missing
    errors.sort(key=lambda x: x["type"] != "extra_forbidden")
    e = errors[0]
    parts = _loc(e)
    loc = ".".join(parts)
    msg = e["msg"].removeprefix("Value error, ")
    same = [x for x in errors if _loc(x) == parts]
    if len(same) > 1:  # a union (e.g. "trajectory" or a number): report the alternative that came closest
        specific = [x for x in same if x["type"] not in _ALTERNATIVE]
        if specific:
            e = specific[0]
            msg = e["msg"].removeprefix("Value error, ")
        else:
            msg = " or ".join(dict.fromkeys(x["msg"].removeprefix("Input should be ") for x in same))
            msg = f"Input should be {msg}"
    got = e.get("input")
    if e["type"] == "missing":
        return f"{loc}: required key missing"
    if e["type"] == "extra_forbidden":
        return f"{loc}: unknown key{_did_you_mean(e['loc'], root)}"
    if e["type"] == "union_tag_not_found":
        return f"{loc}.kind: required key missing (one of {', '.join(EVENT_KINDS)})"
    if e["type"] == "union_tag_invalid":
        return f"{loc}.kind: unknown event kind (known: {', '.join(EVENT_KINDS)}), got {e['ctx']['tag']!r}"
    if msg.startswith("@"):  # a validator that names its key (pantilt_mj.sim.events.located)
        key, _, text = msg[1:].partition(": ")
        return f"{loc + '.' if loc else ''}{key}: {text}"
    if isinstance(got, dict):
        return f"{loc}: {msg}"
    return f"{loc}: {msg}, got {got!r}"


def toml_error(msg: str, text: str) -> str:
    """tomllib's message as ``line N, column M: reason (the line's text)``."""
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
    shown = lines[line - 1].strip() if 0 < line <= len(lines) else ""
    return f"line {line}, column {col}: TOML syntax error: {reason}" + (f" in {shown!r}" if shown else "")
