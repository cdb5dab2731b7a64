"""What a built-in kind is (:class:`KindInfo`), and the controller object of a kind in a module of its own
(:class:`KernelLaw`: its kernel's arrays). docs/controllers.md, "Adding a built-in kind"."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba.core.ccallback import CFunc

from .hybrid import G_TAUMAX, TorqueLimited
from .signals import Signal

__all__ = ["KindInfo", "KernelLaw", "Tunable"]


@dataclass(frozen=True)
class Tunable:
    """A ``[controller]`` key the tuner may set (``pantilt-mj tune``), drawn log-uniform in [low, high].

    ``low``/``high``: one entry per joint for a per-joint key (pan, tilt), one for a scalar key, four for
    ``Upsilon`` (J entries then Fs entries), in the key's own unit (scenarios/README.md). A user's controller
    declares its own as a class attribute ``tunable`` of these, with keys of its ``[controller.params]``.
    """

    key: str
    low: tuple[float, ...]
    high: tuple[float, ...]

    def names(self) -> list[str]:
        """The study's parameter names: ``Kp.pan``, ``Kp.tilt``; ``Upsilon.0`` … ; a scalar key's own name."""
        if len(self.low) == 1:
            return [self.key]
        labels = ("pan", "tilt") if len(self.low) == 2 else tuple(str(i) for i in range(len(self.low)))
        return [f"{self.key}.{x}" for x in labels]


@dataclass(frozen=True)
class KindInfo:
    """A built-in kind: its kernel's variant (``kind``) and C entry (:func:`pantilt_mj.control.kernel.kernel_entry`),
    whether it reads q̂̈, the signals it records, its own ``[controller]`` keys, and (for a kind added with
    :func:`pantilt_mj.control.base.register_kind`, or in its own module) ``build(ctx, keys)`` → its controller (a :class:`KernelLaw`); ``keys`` maps each of
    its keys to the scenario's value (Kp, Kd, Ki as (n,) arrays, the gain rule's where not given); ``tunable``:
    the keys ``pantilt-mj tune`` may set with their ranges (docs/controllers.md, "Tunable keys")."""

    kind: int
    reads_acceleration: bool
    signals: tuple[Signal, ...]
    keys: tuple[str, ...]
    entry: CFunc
    build: Callable[[Any, dict[str, Any]], "KernelLaw"] | None = None  # (ControllerContext, keys)
    tunable: tuple[Tunable, ...] = ()

    @property
    def signal(self) -> str:
        """Deprecated (metrics' ``theta_hat_signal``, one release): the meaning of the kind's first signal."""
        return self.signals[0].meaning if self.signals else "unused (NaN)"



class KernelLaw(TorqueLimited):
    """The controller of a kind in its own module: its kernel's arrays around its entry.

    ``ctx``: the run's :class:`~pantilt_mj.control.base.ControllerContext`. ``gains`` (rows, n): the kind's
    per-joint gains in its own row order; row G_TAUMAX (6) is the actuator limit and is set here from
    ``ctx.tau_max`` (the kernel saturates at it). ``scal``: its scalars; ``mem_rows``: rows of its (rows, n)
    memory; ``phi``: its estimates' initial values. :meth:`reset` zeroes ``int_e`` and ``mem`` and puts
    ``phi`` back.
    """

    def __init__(self, info: KindInfo, ctx: Any, gains: np.ndarray, scal: np.ndarray | None = None,
                 mem_rows: int = 1, phi: np.ndarray | None = None) -> None:
        n = ctx.n
        g = np.asarray(gains, dtype=float).reshape(-1, n)
        self.gains = np.zeros((max(len(g), G_TAUMAX + 1), n))
        self.gains[: len(g)] = g
        self.gains[G_TAUMAX] = ctx.tau_max
        self.scal = np.zeros(1) if scal is None else np.array(scal, dtype=float)
        self.int_e, self.mem = np.zeros(n), np.zeros((mem_rows, n))
        self._phi0 = np.zeros(0) if phi is None else np.array(phi, dtype=float)
        self.phi = self._phi0.copy()
        self.out = np.zeros((4, n))
        self.signals, self.sig = info.signals, np.full((len(info.signals), n), np.nan)
        self.kind, self.entry, self.reads_acceleration = info.kind, info.entry.address, info.reads_acceleration

    def reset(self) -> None:
        self.int_e[:] = 0.0
        self.mem[:] = 0.0
        self.phi[:] = self._phi0
