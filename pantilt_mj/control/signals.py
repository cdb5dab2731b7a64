"""What a controller records: its signals, each by name with unit and meaning.

Every controller kind declares the signals it records (:class:`Signal`); the run's record gets one
block of columns per controller, named after them (:class:`pantilt_mj.sim.record.Record`), and the
metrics, the recording's panels and the reports read them by name. A kind's kernel writes the
values of tick k into its ``sig`` array, shape (len(signals), n), row i the i-th declared signal.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import NamedTuple

from ..errors import UserError

__all__ = ["Signal", "signals_from"]


class Signal(NamedTuple):
    """One recorded signal: ``name`` (the record's column, metrics and recording key), ``unit`` (SI, e.g.
    "N·m"), ``meaning`` (one line, with the paper's equation where there is one); n values per tick."""

    name: str
    unit: str
    meaning: str


def signals_from(decl: Iterable[object], reserved: Iterable[str], where: str) -> tuple[Signal, ...]:
    """Validated signals from a declaration of (name, unit, meaning) triples; ``reserved``: names taken by
    the record's common fields; ``where``: the key errors name (e.g. ``controller.kind: m:Name.signals``)."""
    taken = set(reserved)
    out: list[Signal] = []
    try:
        items = list(decl)
    except TypeError:
        raise UserError(f"{where}: must be a sequence of (name, unit, meaning), got {decl!r}") from None
    for d in items:
        if not (isinstance(d, (tuple, list)) and len(d) == 3 and all(isinstance(x, str) for x in d)):
            raise UserError(f"{where}: each signal is (name, unit, meaning), three strings; got {d!r}")
        name = d[0]
        if not name.isidentifier():
            raise UserError(f"{where}: signal name {name!r} must be an identifier (letters, digits, _)")
        if name in taken:
            raise UserError(f"{where}: signal name {name!r} is taken (a record field or another signal)")
        taken.add(name)
        out.append(Signal(*d))
    return tuple(out)
