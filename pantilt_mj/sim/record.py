"""The run record: every signal of every control tick, in one preallocated array.

One row per control tick. Column layout (n joints): ``t`` first, then each per-joint field in
:data:`FIELDS` order, ``n`` columns each (the loop's signals, common to every controller), then the
controller's own block: each of its declared signals (:class:`pantilt_mj.control.signals.Signal`,
e.g. the hybrid law's ``theta_hat``, ``J_hat``, ``Fs_hat``, ``delta``), ``n`` columns each. Column
offsets are derived from that order (:func:`column`, :data:`FIELD_INDEX`), never typed in. Units
are SI (rad, rad/s, rad/s², N·m, kg·m²).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..control.signals import Signal

__all__ = ["FIELDS", "FIELD_INDEX", "Record", "column", "width"]

# name -> (unit, meaning). Order is the row layout after the time column.
FIELDS: dict[str, tuple[str, str]] = {
    "q": ("rad", "true joint angle (MuJoCo qpos)"),
    "qd": ("rad/s", "true joint velocity"),
    "qdd": ("rad/s²", "true joint acceleration (MuJoCo qacc)"),
    "y": ("rad", "encoder reading"),
    "q_hat": ("rad", "observer position estimate"),
    "qd_hat": ("rad/s", "observer velocity estimate"),
    "qdd_hat": ("rad/s²", "observer acceleration estimate"),
    "q_des": ("rad", "desired position q_d"),
    "qd_des": ("rad/s", "desired velocity"),
    "qdd_des": ("rad/s²", "desired acceleration"),
    "e": ("rad", "position error the controller sees, q_d − q̂ (eq 12)"),
    "r_h": ("rad/s", "the controller's filtered error (eq 14 for the hybrid law)"),
    "tau": ("N·m", "torque applied, after saturation"),
    "tau_dist": ("N·m", "external disturbance torque applied to the plant"),
}
#: a field's position in :data:`FIELDS` (its block starts at column 1 + index · n)
FIELD_INDEX: dict[str, int] = {name: i for i, name in enumerate(FIELDS)}


def column(name: str, n: int) -> int:
    """The first column of common field ``name`` in a row for ``n`` joints (its joint j: + j)."""
    return 1 + FIELD_INDEX[name] * n


def width(n: int, signals: int = 0) -> int:
    """Columns of a record row for ``n`` joints and a controller with ``signals`` signals."""
    return 1 + n * (len(FIELDS) + signals)


@dataclass
class Record:
    """A preallocated record of ``capacity`` ticks for ``n`` joints and the controller's ``signals``.

    ``data`` has shape ``(capacity, width(n, len(signals)))``; ``size`` rows are filled. ``first``: the
    tick of row 0 (a window of a longer run, :class:`pantilt_mj.sim.loop.ClosedLoop`; 0 for a whole run).
    """

    n: int
    capacity: int
    signals: tuple[Signal, ...] = ()
    data: np.ndarray = field(init=False, repr=False)
    size: int = 0
    first: int = 0

    def __post_init__(self) -> None:
        self.signals = tuple(Signal(*s) for s in self.signals)
        self._index = {**FIELD_INDEX, **{s.name: len(FIELDS) + i for i, s in enumerate(self.signals)}}
        if len(self._index) != len(FIELDS) + len(self.signals):
            raise ValueError(f"signals: names must be distinct and not record fields, got {self.signals!r}")
        self.data = np.full((self.capacity, width(self.n, len(self.signals))), np.nan)

    @property
    def t(self) -> np.ndarray:
        """Tick times (s), shape (size,)."""
        return self.data[: self.size, 0]

    @property
    def names(self) -> tuple[str, ...]:
        """Every per-joint column block by name: the common fields, then the controller's signals."""
        return tuple(self._index)

    def __contains__(self, name: object) -> bool:
        return name == "t" or name in self._index

    def __getitem__(self, name: str) -> np.ndarray:
        """The filled part of a field or signal, shape (size, n); KeyError for a name the record lacks."""
        if name == "t":
            return self.t
        i = self._index[name]
        return self.data[: self.size, 1 + i * self.n : 1 + (i + 1) * self.n]

    def get(self, name: str) -> np.ndarray:
        """``record[name]``, or NaN of that shape when this controller does not record ``name``."""
        return self[name] if name in self else np.full((self.size, self.n), np.nan)

    def arrays(self) -> dict[str, np.ndarray]:
        """Every field and signal by name, copies trimmed to ``size``."""
        out = {"t": self.t.copy()}
        out.update({k: self[k].copy() for k in self._index})
        return out

    def rows(self, start: int, stop: int) -> "Record":
        """Rows ``start:stop`` as a record of their own (a copy; ``first`` moves with them)."""
        out = Record(n=self.n, capacity=stop - start, signals=self.signals, first=self.first + start)
        out.data[:] = self.data[start:stop]
        out.size = stop - start
        return out

    @classmethod
    def from_arrays(cls, arrays: Mapping[str, np.ndarray], signals: Sequence[Signal] | None = None) -> "Record":
        """A record from named arrays (e.g. loaded from ``record.npz``); ``signals``: the controller's
        (default: every array that is not a field, with unit and meaning unknown)."""
        t = np.asarray(arrays["t"], dtype=float)
        n = np.asarray(arrays["q"]).shape[1]
        if signals is None:
            signals = [Signal(k, "", "") for k in arrays if k != "t" and k not in FIELDS]
        rec = cls(n=n, capacity=len(t), signals=tuple(signals))
        rec.size = len(t)
        rec.data[:, 0] = t
        for k, i in rec._index.items():
            if k in arrays:
                rec.data[:, 1 + i * n : 1 + (i + 1) * n] = arrays[k]
        return rec
