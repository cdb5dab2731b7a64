"""The bounds of a scenario's numbers: every key that sizes an allocation or a loop, and every physical key.

A size-like key (a latency ring, a delay line, a run's ticks, solver iterations) is bounded by what the machine
can hold; a physical key by what no real pan-tilt could ever exceed, so nothing finite but absurd (``l2 = 1e300``,
``bias = 1e300``) reaches the model, the kernels or the JSON. Each bound is a named :class:`Bound` with its reason;
the schema (:mod:`pantilt_mj.scenario.schema`, :mod:`pantilt_mj.sim.events`) puts it in the key's constraints
and its description, so scenarios/README.md states it. A top-level module importing nothing of the package:
the event schema and the scenario schema both read it (no import cycle).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Any, Literal, Union

from pydantic import Field

__all__ = ["Bound", "bounded", "per_joint"]  # and the bounds, MAX_* and MIN_*


@dataclass(frozen=True)
class Bound:
    """A limit of a scenario key: ``limit`` in ``unit`` (an upper bound; ``least``: a lower one), and ``why``."""

    limit: float
    unit: str
    why: str
    least: bool = False

    def says(self) -> str:
        """The bound as a description states it, e.g. ``at most 100 m (a pan-tilt's arm, not a crane)``."""
        unit = f" {self.unit}" if self.unit else ""
        return f"{'at least' if self.least else 'at most'} {self.limit:g}{unit} ({self.why})"

    def constraints(self, signed: bool = False) -> dict[str, float]:
        """The pydantic constraints: ``le`` (``ge`` for a lower bound); ``signed``: ``-limit ≤ x ≤ limit``."""
        if self.least:
            return {"ge": self.limit}
        return {"ge": -self.limit, "le": self.limit} if signed else {"le": self.limit}


def bounded(bound: Bound, default: Any, description: str, signed: bool = False, **kw: Any) -> Any:
    """A pydantic ``Field`` bounded by ``bound`` (``signed``: in magnitude), its description ending with the bound;
    ``kw``: the key's other constraints (``gt=0``, ...)."""
    return Field(default, **{**bound.constraints(signed), **kw}, description=f"{description}; {bound.says()}")


def per_joint(bound: Bound) -> Any:
    """A per-joint value (``[pan, tilt]`` or ``{pan = .., tilt = ..}``), each entry at most ``bound`` in magnitude
    (its sign is checked where the plant is built)."""
    entry = Annotated[float, Field(**bound.constraints(signed=True))]
    return Union[Annotated[list[entry], Field(min_length=2, max_length=2)], dict[Literal["pan", "tilt"], entry]]


# -- sizes: what a run allocates or loops over ---------------------------------------------------------------------
MAX_DELAY_TICKS = Bound(1000, "control ticks", "1 s at the default 1 kHz, a delay no loop here survives; "
                        "the delay's ring holds a row per tick")
MAX_RUN_TICKS = Bound(10**8, "control ticks", "28 h at 1 kHz; a torque event over the whole run holds 8 bytes "
                      "a tick, 0.8 GB")
MAX_DURATION = Bound(1e6, "s", "11.6 days simulated; the 1000-period soak is 6283 s")
MAX_CONTROL_RATE = Bound(1e6, "Hz", "a 1 µs control period, the shortest physics step")
MIN_TIMESTEP = Bound(1e-6, "s", "a 1 MHz physics rate; finer only multiplies the steps of a run", least=True)
MAX_TIMESTEP = Bound(0.1, "s", "a coarser step cannot follow the 1 Hz trajectory")
MAX_NOSLIP_ITERATIONS = Bound(1000, "iterations", "MuJoCo's noslip solver converges in tens; each runs every "
                              "physics step")
MAX_COUNTS_PER_REV = Bound(10**9, "counts", "the finest encoders made count about 2^29 = 5.4e8 a turn")
MAX_GLITCH_COUNTS = Bound(10**9, "counts", "a whole turn of the finest encoder, a glitch no real counter makes")

# -- physics: what no real pan-tilt could exceed ---------------------------------------------------------------------
MAX_LENGTH = Bound(100.0, "m", "a pan-tilt's arm, not a crane")
MAX_MASS = Bound(1e6, "kg", "a thousand tonnes: no load a pan-tilt carries")
MAX_INERTIA = Bound(1e6, "kg·m²", "a thousand tonnes at a metre; the paper's motors have a few kg·m²")
MAX_TORQUE = Bound(1e6, "N·m", "a ship's-crane drive; the paper's motors give tens of N·m")
MAX_DAMPING = Bound(1e6, "N·m·s/rad", "a drive this viscous could not turn at all")
MAX_STIFFNESS = Bound(1e9, "N·m/rad", "stiffer than a solid steel shaft of a pan-tilt's size (about 1e6)")
MAX_ANGLE = Bound(100.0, "rad", "16 turns, past any cable wrap")
MAX_BACKLASH = Bound(1.0, "rad", "a dead band of a radian is a broken gear")
MAX_TIME_CONSTANT = Bound(1e3, "s", "far slower than any run's dynamics")
MAX_RATIO = Bound(1e3, "", "a factor a thousand off the nominal is another machine")
MAX_COGGING_PERIODS = Bound(1e4, "per revolution", "finer than any motor's slot count (tens to hundreds)")
MAX_FREQUENCY = Bound(1e6, "Hz", "past any sensor's or filter's corner at these control rates")
MAX_ACCELERATION = Bound(1e6, "rad/s²", "beyond any angular-acceleration sensor's range")
MAX_NOISE_DENSITY = Bound(1e3, "rad/s²/√Hz", "a sensor this noisy reads nothing but noise")
MAX_NOISE_COUNTS = Bound(1e6, "counts", "noise of a million counts reads nothing but noise")
MAX_OBSERVER_GAIN = Bound(1e6, "", "the Hurwitz coefficients are of order 1")
MAX_CONTROLLER_NUMBER = Bound(1e12, "(SI units)", "no tuning needs more; 1e9 is what a file writes for "
                              "'unbounded'")
