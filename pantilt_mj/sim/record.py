"""The run record: every signal of every control tick, in one preallocated array.

One row per control tick. Column layout (n joints): ``t`` first, then each
per-joint field in :data:`FIELDS` order, ``n`` columns each. The loop's tick
kernel writes rows in exactly this order; metrics and recordings read named
views. Units are SI (rad, rad/s, rad/s², N·m, kg·m²).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["FIELDS", "Record"]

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
    "e": ("rad", "position error the law sees, q_d − q̂ (eq 12)"),
    "r_h": ("rad/s", "filtered error (eq 14)"),
    "tau": ("N·m", "torque applied, after saturation"),
    "theta_hat": ("N·m", "learning feedforward ϑ̂ (eq 22)"),
    "J_hat": ("kg·m²", "adaptive motor-inertia estimate Ĵ (NaN without AFB)"),
    "Fs_hat": ("N·m", "adaptive static-friction estimate F̂s"),
    "tau_dist": ("N·m", "external disturbance torque applied to the plant"),
}


def width(n: int) -> int:
    """Columns of a record row for ``n`` joints."""
    return 1 + n * len(FIELDS)


@dataclass
class Record:
    """A preallocated record of ``capacity`` ticks for ``n`` joints.

    ``data`` has shape ``(capacity, width(n))``; ``size`` rows are filled. ``first``: the tick of row 0
    (a window of a longer run, :class:`pantilt_mj.sim.loop.ClosedLoop`; 0 for a whole run).
    """

    n: int
    capacity: int
    data: np.ndarray = field(init=False, repr=False)
    size: int = 0
    first: int = 0

    def __post_init__(self) -> None:
        self.data = np.full((self.capacity, width(self.n)), np.nan)

    @property
    def t(self) -> np.ndarray:
        """Tick times (s), shape (size,)."""
        return self.data[: self.size, 0]

    def __getitem__(self, name: str) -> np.ndarray:
        """The filled part of a field, shape (size, n)."""
        if name == "t":
            return self.t
        i = list(FIELDS).index(name)
        return self.data[: self.size, 1 + i * self.n : 1 + (i + 1) * self.n]

    def arrays(self) -> dict[str, np.ndarray]:
        """Every field by name, copies trimmed to ``size``."""
        out = {"t": self.t.copy()}
        out.update({k: self[k].copy() for k in FIELDS})
        return out

    def rows(self, start: int, stop: int) -> "Record":
        """Rows ``start:stop`` as a record of their own (a copy; ``first`` moves with them)."""
        out = Record(n=self.n, capacity=stop - start, first=self.first + start)
        out.data[:] = self.data[start:stop]
        out.size = stop - start
        return out

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray]) -> "Record":
        """A record from named arrays (e.g. loaded from ``record.npz``)."""
        t = np.asarray(arrays["t"], dtype=float)
        n = np.asarray(arrays["q"]).shape[1]
        rec = cls(n=n, capacity=len(t))
        rec.size = len(t)
        rec.data[:, 0] = t
        for i, k in enumerate(FIELDS):
            if k in arrays:
                rec.data[:, 1 + i * n : 1 + (i + 1) * n] = arrays[k]
        return rec
