"""Scenario events on a timeline: plant changes, torque disturbances, sensor and actuator faults.

A scenario's ``[[events]]`` list holds one table per event, told apart by its
``kind`` (a pydantic discriminated union, :data:`Event`). Every event has a
``at`` time (s, run time; ``start`` is accepted as an alias) and, where it
applies, an ``end``. Before a run,
:func:`compile_events` turns the list into what the loop
(:class:`~pantilt_mj.sim.loop.ClosedLoop`) executes:

* **actions** (:class:`~pantilt_mj.sim.loop.Action`), applied in Python at the
  control tick an event falls on, before that tick's first physics step, each
  through the owner of what it changes: plant changes through the plant
  (:class:`~pantilt_mj.plant.model.Plant`: armature, friction, damping, the
  tilt body's mass properties, and the truth the metrics read), encoder faults
  through the encoder (``Encoder.set``) and actuator faults through the loop
  (``ClosedLoop.set_torque_limit``: MuJoCo's ``ctrlrange`` and the controller's
  saturation together). Each event class compiles itself (its ``compile``);
* a **disturbance** array ``(ticks, n)`` of external joint torques (N·m),
  written to ``qfrc_applied`` by the tick kernel; several torque events add up.

Timing: an event at time t falls on the first control tick k with k·dt ≥ t
(dt = 1 / control_rate). The loop applies tick k's actions between chunks of
physics steps, before tick k's first physics step, on both engines: a plant
change written at tick k acts from that step on, and torque-limit and encoder
changes on tick k itself.

Semantics, per event kind (the keys are in scenarios/README.md):

* plant changes (``motor_inertia``, ``static_friction``, ``viscous_friction``,
  ``payload``): ``profile = "step"`` sets the new value at ``start`` and, when
  ``end`` is given, restores the value it replaced at ``end``;
  ``profile = "drift"`` ramps linearly from the value at ``start`` to the
  target at ``end`` (required), updated every :data:`DRIFT_UPDATE_S` (10 ms,
  to keep the tick cheap), then holds the target. ``scale`` is relative to the
  model's nominal value (the compiled MJCF with the scenario's overrides).
  After an inertial change (armature, payload) the plant recomputes the
  model's derived constants (``mj_setConst``).
* ``payload``: a point mass at the tilt rod's tip (distance l2 from the tilt
  pivot, on the rod's axis), e.g. a heavier camera: the tilt body's mass,
  centre of mass and inertia about the new centre of mass change consistently
  (parallel-axis theorem); the rod's axial inertia is unchanged.
* torques (``torque_sine``, ``torque_step``, ``torque_pulse``,
  ``torque_random``, ``torque_step_train``): added to the joint torque over
  [start, end) (default: to the end of the run). ``torque_sine`` takes its
  period in s or its ``frequency`` in Hz; ``torque_step_train`` repeats a
  step of ``value`` for ``duty`` of every ``period`` (0 or −value between). ``torque_random`` is Gaussian noise band-limited to
  ``bandwidth`` Hz (FFT brick-wall filter of white noise drawn from
  ``seed``, or from the scenario's seed and the event's index), zero mean,
  scaled to RMS ``std`` exactly over its window.
* encoder faults act on both joints (one encoder board, one ``params``
  vector): ``encoder_dropout`` holds the last reading over [start, end);
  ``encoder_glitch`` adds ``counts`` to the count over [start, end) (default
  one control tick: a single wrong-count burst); ``encoder_noise`` sets the
  noise std to ``noise_counts`` over [start, end) (the loop then pre-draws
  the noise even when the configured noise is 0); ``encoder_resolution``
  switches to ``counts_per_rev`` over [start, end).
* ``torque_limit``: the actuator limit of one joint (the law's saturation and
  MuJoCo's ``ctrlrange``, together) over [start, end), restored at the end.

Events without ``end`` are permanent changes (a torque lasts to the end of
the run). Two events that change the same parameter (same kind, same joint;
for encoder faults same kind) must not overlap in time: the intervals are
[start, end), and a permanent change occupies its start instant only, so a
later event may change the same parameter again.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Annotated, ClassVar, Literal, Union, get_args

import numpy as np
from pydantic import AliasChoices, BaseModel, ConfigDict, Field, model_validator

from .. import bounds as B
from ..bounds import bounded

if TYPE_CHECKING:  # pragma: no cover
    from ..plant.model import Plant
    from ..sensing.encoder import Encoder
    from .loop import Action, ClosedLoop

__all__ = [
    "DRIFT_UPDATE_S", "Event", "EVENT_KINDS", "compile_events", "event_spans", "event_records",
    "timeline_problem", "needs_noise", "located", "is_disturbance", "without_disturbances",
]

#: Update interval of a drift (s): a drifting parameter is rewritten every 10 ms.
DRIFT_UPDATE_S = 0.01

Joint = Literal["pan", "tilt"]
_JOINTS = ("pan", "tilt")

_MARK = "@"


def located(key: str, text: str) -> ValueError:
    """A validation error that names its key: the scenario loader prints ``<loc>.<key>: <text>``."""
    return ValueError(f"{_MARK}{key}: {text}")


class _EventBase(BaseModel):
    """An ``[[events]]`` table: strict numbers (never a string or a bool; an integer is fine for a float), each
    bounded (:mod:`pantilt_mj.bounds`; its times by the run)."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, validate_default=True, strict=True)

    # The key is `at` (the trajectory's `start` is its start-up envelope); `start` stays accepted.
    start: float = Field(ge=0, validation_alias=AliasChoices("at", "start"),
                         description="s, run time the event begins (`start` is accepted as an alias)")
    end: float | None = Field(None, description="s, run time it ends (must be after start); see the kind for the default")
    label: str = Field("", description="name in tables, metrics and recordings (default built from the kind and values)")

    @model_validator(mode="before")
    @classmethod
    def _one_time_key(cls, data: object) -> object:
        if isinstance(data, dict) and "at" in data and "start" in data:
            raise located("start", "give `at` or its alias `start`, not both")
        return data

    @model_validator(mode="after")
    def _end_after_start(self) -> "_EventBase":
        if self.end is not None and not self.end > self.start:
            raise located("end", f"must be after `at` ({self.start:g} s), got {self.end!r}")
        return self

    # -- helpers -----------------------------------------------------------
    def t_end(self) -> float | None:
        """When the event stops acting (None: permanent, or to the end of the run)."""
        return self.end

    def resource(self) -> tuple[str, ...] | None:
        """What the event changes; two events on the same resource must not overlap (None: additive)."""
        return None

    def describe(self) -> str:
        return self.kind  # type: ignore[attr-defined]

    def name(self) -> str:
        return self.label or self.describe()

    def compile(self, c: "_Compiler", index: int) -> None:  # pragma: no cover - every kind overrides it
        """Add what this event does to the run being compiled (``index``: its place in the scenario's list)."""
        raise NotImplementedError(self.kind)  # type: ignore[attr-defined]


class _Change(_EventBase):
    """An event that sets one parameter (its :meth:`resource`) through the parameter's owner, and puts it
    back at ``end`` (where the kind has one)."""

    def setter(self, c: "_Compiler") -> "_Setter":  # pragma: no cover - every kind overrides it
        """How this kind's parameter is read (its nominal value) and written (through its owner)."""
        raise NotImplementedError

    def target(self, nominal: float) -> float:  # pragma: no cover - every kind overrides it
        """The value the event sets, given the parameter's nominal value."""
        raise NotImplementedError

    def restore_tick(self, c: "_Compiler", k0: int) -> int | None:
        """The tick the replaced value comes back (None: a permanent change)."""
        end = self.t_end()
        return None if end is None else max(c.tick(end), k0 + 1)

    def compile(self, c: "_Compiler", index: int) -> None:
        s, res = c.setter(self), self.resource()
        before, target, k0 = c.current(res, s.nominal), self.target(s.nominal), c.tick(self.start)
        c.act(k0, s, target, self.name())
        back = self.restore_tick(c, k0)
        if back is None:
            c.hold(res, target)
        else:
            c.act(back, s, before, self.name())
            c.hold(res, before)


def _fmt(x: float) -> str:
    return f"{x:g}"


# -- plant changes ------------------------------------------------------------
class _PlantChange(_Change):
    profile: Literal["step", "drift"] = Field(
        "step", description="'step': new value at start (old one back at end, if given); "
                            "'drift': linear ramp from start to end (required), then held")

    @model_validator(mode="after")
    def _drift_needs_end(self) -> "_PlantChange":
        if self.profile == "drift" and self.end is None:
            raise located("end", "required with profile = 'drift', got None")
        return self

    def describe(self) -> str:
        return f"{self._what()} ({self.profile})"

    def compile(self, c: "_Compiler", index: int) -> None:
        if self.profile != "drift":
            super().compile(c, index)
            return
        s, res = c.setter(self), self.resource()
        before, target = c.current(res, s.nominal), self.target(s.nominal)
        k0, k1 = c.tick(self.start), c.tick(self.end)  # type: ignore[arg-type]
        span = max(k1 - k0, 1)
        for k in range(k0, k1, c.drift_every):
            c.act(k, s, before + (target - before) * (k - k0) / span, self.name())
        c.act(k1, s, target, self.name())
        c.hold(res, target)

    def _what(self) -> str:  # pragma: no cover - overridden
        return self.kind  # type: ignore[attr-defined]


class _JointParamChange(_PlantChange):
    joint: Joint = Field(description="the joint")
    scale: float | None = bounded(B.MAX_RATIO, None, "new value as a multiple of the nominal value (give value or "
                                  "scale)", ge=0)

    _unit = ""
    _param: ClassVar[str] = ""  # the plant's parameter (Plant.PARAMS)

    @model_validator(mode="after")
    def _one_of(self) -> "_JointParamChange":
        if (self.value is None) == (self.scale is None):  # type: ignore[attr-defined]
            raise located("value", f"give exactly one of value and scale, got value = {self.value!r}, "  # type: ignore[attr-defined]
                                   f"scale = {self.scale!r}")
        return self

    def resource(self) -> tuple[str, ...]:
        return (self.kind, self.joint)  # type: ignore[attr-defined]

    def setter(self, c: "_Compiler") -> "_Setter":
        name, joint = self._param, self.joint
        return _Setter(c.plant.param(name, joint), lambda loop, v: loop.plant.set_param(name, joint, v))

    def target(self, nominal: float) -> float:
        return self.value if self.value is not None else self.scale * nominal  # type: ignore[attr-defined]

    def _what(self) -> str:
        v = f"×{_fmt(self.scale)}" if self.scale is not None else f"{_fmt(self.value)} {self._unit}"  # type: ignore[attr-defined]
        return f"{self.kind} {self.joint} → {v}"  # type: ignore[attr-defined]


class MotorInertia(_JointParamChange):
    """Motor inertia J (MuJoCo dof_armature) of one joint changes; a step without end is permanent."""

    kind: Literal["motor_inertia"]
    value: float | None = bounded(B.MAX_INERTIA, None, "kg·m², new motor inertia (armature)", ge=0)
    _unit = "kg·m²"
    _param: ClassVar[str] = "J"


class StaticFriction(_JointParamChange):
    """Static (dry) friction Fs (MuJoCo dof_frictionloss) of one joint changes; a step without end is permanent."""

    kind: Literal["static_friction"]
    value: float | None = bounded(B.MAX_TORQUE, None, "N·m, new static friction (frictionloss)", ge=0)
    _unit = "N·m"
    _param: ClassVar[str] = "Fs"


class ViscousFriction(_JointParamChange):
    """Viscous friction Fv (MuJoCo dof_damping) of one joint changes; a step without end is permanent."""

    kind: Literal["viscous_friction"]
    value: float | None = bounded(B.MAX_DAMPING, None, "N·m·s/rad, new viscous friction (damping)", ge=0)
    _unit = "N·m·s/rad"
    _param: ClassVar[str] = "Fv"


class Payload(_PlantChange):
    """A point mass appears at the tilt rod's tip (a heavier camera): the tilt body's mass, centre of mass and
    inertia change together (parallel axes); a step without end is permanent."""

    kind: Literal["payload"]
    mass: float = bounded(B.MAX_MASS, ..., "kg, point mass added at the tilt rod's tip (distance l2 from the pivot)",
                          gt=0)

    def resource(self) -> tuple[str, ...]:
        return ("payload",)

    def setter(self, c: "_Compiler") -> "_Setter":
        c.plant.check_payload()
        return _Setter(0.0, lambda loop, v: loop.plant.set_payload(v))

    def target(self, nominal: float) -> float:
        return self.mass

    def _what(self) -> str:
        return f"payload +{_fmt(self.mass)} kg at the tilt tip"


# -- torque disturbances ----------------------------------------------------
class _Torque(_EventBase):
    joint: Joint = Field(description="the joint")

    def last_tick(self, c: "_Compiler", k0: int) -> int:
        """One past the last tick the torque acts on."""
        end = self.t_end()
        return c.ticks if end is None else min(c.ticks, c.tick(end))

    def torque(self, c: "_Compiler", t: np.ndarray, index: int) -> np.ndarray | float:  # pragma: no cover
        """The torque (N·m) at run times ``t`` (s)."""
        raise NotImplementedError

    def compile(self, c: "_Compiler", index: int) -> None:
        k0 = c.tick(self.start)
        k1 = self.last_tick(c, k0)
        if k1 > k0:
            c.add_torque(_JOINTS.index(self.joint), k0, k1, self.torque(c, np.arange(k0, k1) * c.dt, index))


class TorqueSine(_Torque):
    """A sinusoidal external torque: amplitude · sin(2π t / period + phase), t the run time; end default: the run's end."""

    kind: Literal["torque_sine"]
    amplitude: float = bounded(B.MAX_TORQUE, ..., "N·m", signed=True)
    period: Literal["trajectory"] | Annotated[float, Field(gt=0, le=B.MAX_DURATION.limit)] = Field(
        "trajectory", description="s; 'trajectory': the desired trajectory's period (2π s for eq 42); "
        f"{B.MAX_DURATION.says()}")
    frequency: float | None = bounded(B.MAX_FREQUENCY, None, "Hz, in place of period (period = 1 / frequency)", gt=0)
    phase: float = bounded(B.MAX_ANGLE, 0.0, "rad", signed=True)

    @model_validator(mode="before")
    @classmethod
    def _period_or_frequency(cls, data: object) -> object:
        if isinstance(data, dict) and "period" in data and data.get("frequency") is not None:
            raise located("frequency", "give period or frequency, not both")
        return data

    def period_s(self, trajectory_period: float) -> float:
        """The sine's period (s), given the trajectory's."""
        if self.frequency is not None:
            return 1.0 / self.frequency
        return trajectory_period if self.period == "trajectory" else float(self.period)

    def torque(self, c: "_Compiler", t: np.ndarray, index: int) -> np.ndarray:
        return self.amplitude * np.sin(2.0 * np.pi * t / self.period_s(c.period) + self.phase)

    def describe(self) -> str:
        p = (f"{_fmt(self.frequency)} Hz" if self.frequency is not None else
             "period T" if self.period == "trajectory" else f"period {_fmt(self.period)} s")
        return f"sine {_fmt(self.amplitude)} N·m, {p}, on {self.joint}"


class TorqueStep(_Torque):
    """A constant external torque from start; end default: the run's end."""

    kind: Literal["torque_step"]
    value: float = bounded(B.MAX_TORQUE, ..., "N·m", signed=True)

    def torque(self, c: "_Compiler", t: np.ndarray, index: int) -> float:
        return self.value

    def describe(self) -> str:
        return f"step {_fmt(self.value)} N·m on {self.joint}"


class TorquePulse(_Torque):
    """A rectangular torque pulse of ``width`` seconds (a knock); no end key."""

    kind: Literal["torque_pulse"]
    value: float = bounded(B.MAX_TORQUE, ..., "N·m", signed=True)
    width: float = bounded(B.MAX_DURATION, ..., "s, pulse length (at least one control tick is applied)", gt=0)

    @model_validator(mode="after")
    def _no_end(self) -> "TorquePulse":
        if self.end is not None:
            raise located("end", f"not used by torque_pulse (it lasts width = {self.width:g} s), got {self.end!r}")
        return self

    def t_end(self) -> float:
        return self.start + self.width

    def last_tick(self, c: "_Compiler", k0: int) -> int:
        return min(c.ticks, max(super().last_tick(c, k0), k0 + 1))  # at least one tick

    def torque(self, c: "_Compiler", t: np.ndarray, index: int) -> float:
        return self.value

    def describe(self) -> str:
        return f"pulse {_fmt(self.value)} N·m for {_fmt(self.width)} s on {self.joint}"


class TorqueRandom(_Torque):
    """Band-limited Gaussian torque noise; end default: the run's end."""

    kind: Literal["torque_random"]
    std: float = bounded(B.MAX_TORQUE, ..., "N·m, RMS over the event's window", gt=0)
    bandwidth: float = bounded(B.MAX_FREQUENCY, ..., "Hz, highest frequency kept (at most half the control rate)",
                               gt=0)
    seed: int | None = Field(None, ge=0, description="seed of this event's draw (default: from simulation.seed and the event's index)")

    def torque(self, c: "_Compiler", t: np.ndarray, index: int) -> np.ndarray:
        ss = np.random.SeedSequence([self.seed]) if self.seed is not None else np.random.SeedSequence([c.seed, index, 7])
        return _band_limited(np.random.default_rng(ss), len(t), c.dt, self.bandwidth, self.std)

    def describe(self) -> str:
        return f"random {_fmt(self.std)} N·m RMS, ≤ {_fmt(self.bandwidth)} Hz, on {self.joint}"


class TorqueStepTrain(_Torque):
    """A train of torque steps: ``value`` for ``duty`` of every ``period`` from start, then 0 (``bipolar``: −value
    instead of 0), e.g. a periodic knock or a load switched on and off; end default: the run's end."""

    kind: Literal["torque_step_train"]
    value: float = bounded(B.MAX_TORQUE, ..., "N·m, the step's height", signed=True)
    period: float = bounded(B.MAX_DURATION, ..., "s, from one step's rise to the next", gt=0)
    duty: float = Field(0.5, gt=0, lt=1, description="fraction of each period at value")
    bipolar: bool = Field(False, description="between the steps −value rather than 0 (a square wave of ±value)")

    def torque(self, c: "_Compiler", t: np.ndarray, index: int) -> np.ndarray:
        on = np.mod(t - self.start, self.period) < self.duty * self.period * (1 - 1e-12)
        return np.where(on, self.value, -self.value if self.bipolar else 0.0)

    def describe(self) -> str:
        level = f"±{_fmt(self.value)}" if self.bipolar else f"{_fmt(self.value)}"
        return f"step train {level} N·m, period {_fmt(self.period)} s, duty {_fmt(self.duty)}, on {self.joint}"


# -- sensor faults ------------------------------------------------------------
class _EncoderFault(_Change):
    _setting: ClassVar[str] = ""  # the encoder's setting (Encoder.SETTINGS)

    def resource(self) -> tuple[str, ...]:
        return (self.kind,)  # type: ignore[attr-defined]

    def setter(self, c: "_Compiler") -> "_Setter":
        name = self._setting
        return _Setter(c.encoder.configured(name), lambda loop, v: loop.encoder.set(name, v))


class EncoderDropout(_EncoderFault):
    """The encoder reading is held at its last value (both joints); end default: the run's end."""

    kind: Literal["encoder_dropout"]
    _setting: ClassVar[str] = "hold"

    def target(self, nominal: float) -> float:
        return 1.0

    def describe(self) -> str:
        return "encoder dropout (reading held)"


class EncoderGlitch(_EncoderFault):
    """A wrong-count burst: ``counts`` added to both joints' counts; end default: one control tick."""

    kind: Literal["encoder_glitch"]
    counts: int = bounded(B.MAX_GLITCH_COUNTS, ..., "counts added to the count (nonzero; 2π/counts_per_rev rad "
                          "each)", signed=True)
    _setting: ClassVar[str] = "offset_counts"

    def target(self, nominal: float) -> float:
        return float(self.counts)

    def restore_tick(self, c: "_Compiler", k0: int) -> int | None:
        return k0 + 1 if self.end is None else super().restore_tick(c, k0)  # default: one control tick

    @model_validator(mode="after")
    def _nonzero(self) -> "EncoderGlitch":
        if self.counts == 0:
            raise located("counts", "must be nonzero, got 0")
        return self

    def describe(self) -> str:
        return f"encoder glitch {self.counts:+d} counts"


class EncoderNoise(_EncoderFault):
    """A noise burst: the encoder's noise std becomes ``noise_counts``; end default: the run's end."""

    kind: Literal["encoder_noise"]
    noise_counts: float = bounded(B.MAX_NOISE_COUNTS, ..., "counts, std of the additive Gaussian noise during the "
                                  "event", ge=0)
    _setting: ClassVar[str] = "noise_counts"

    def target(self, nominal: float) -> float:
        return self.noise_counts

    def describe(self) -> str:
        return f"encoder noise {_fmt(self.noise_counts)} counts std"


class EncoderResolution(_EncoderFault):
    """The encoder's resolution changes; permanent without end."""

    kind: Literal["encoder_resolution"]
    counts_per_rev: int = bounded(B.MAX_COUNTS_PER_REV, ..., "counts per revolution during the event", gt=0)
    _setting: ClassVar[str] = "counts_per_rev"

    def target(self, nominal: float) -> float:
        return float(self.counts_per_rev)

    def describe(self) -> str:
        return f"encoder {self.counts_per_rev} counts/rev"


# -- actuator faults ----------------------------------------------------------
class TorqueLimit(_Change):
    """The actuator's torque limit of one joint is reduced (law saturation and ctrlrange together); permanent without end."""

    kind: Literal["torque_limit"]
    joint: Joint = Field(description="the joint")
    value: float | None = bounded(B.MAX_TORQUE, None, "N·m, the limit during the event (give value or scale)", gt=0)
    scale: float | None = bounded(B.MAX_RATIO, None, "the limit as a multiple of the nominal one", gt=0)

    @model_validator(mode="after")
    def _one_of(self) -> "TorqueLimit":
        if (self.value is None) == (self.scale is None):
            raise located("value", f"give exactly one of value and scale, got value = {self.value!r}, scale = {self.scale!r}")
        return self

    def resource(self) -> tuple[str, ...]:
        return ("torque_limit", self.joint)

    def setter(self, c: "_Compiler") -> "_Setter":
        j = _JOINTS.index(self.joint)
        return _Setter(c.plant.torque_limit(self.joint), lambda loop, v: loop.set_torque_limit(j, v))

    def target(self, nominal: float) -> float:
        return self.value if self.value is not None else self.scale * nominal

    def describe(self) -> str:
        v = f"×{_fmt(self.scale)}" if self.scale is not None else f"{_fmt(self.value)} N·m"
        return f"torque limit {self.joint} → {v}"


EVENT_CLASSES = (MotorInertia, StaticFriction, ViscousFriction, Payload, TorqueSine, TorqueStep, TorquePulse,
                 TorqueRandom, TorqueStepTrain, EncoderDropout, EncoderGlitch, EncoderNoise, EncoderResolution, TorqueLimit)
EVENT_KINDS: tuple[str, ...] = tuple(get_args(c.model_fields["kind"].annotation)[0] for c in EVENT_CLASSES)

Event = Annotated[
    Union[MotorInertia, StaticFriction, ViscousFriction, Payload, TorqueSine, TorqueStep, TorquePulse,
          TorqueRandom, TorqueStepTrain, EncoderDropout, EncoderGlitch, EncoderNoise, EncoderResolution, TorqueLimit],
    Field(discriminator="kind"),
]


# -- validation against the run -----------------------------------------------
def _interval(ev: _EventBase, dt: float) -> tuple[float, float]:
    """[a, b) the event occupies its resource; a permanent change occupies its start instant."""
    end = ev.t_end()
    if end is None:
        if isinstance(ev, EncoderGlitch):
            return ev.start, ev.start + dt
        return ev.start, ev.start
    return ev.start, end


def _overlap(a: tuple[float, float], b: tuple[float, float]) -> bool:
    if a[0] == b[0]:
        return True
    return a[0] < b[1] and b[0] < a[1]


def timeline_problem(events: Sequence[_EventBase], duration: float, control_rate: float) -> str | None:
    """The first problem of an event list on a run of ``duration`` s, as ``events.I.key: reason, got V``."""
    tol = 1e-9 * max(1.0, duration)
    dt = 1.0 / control_rate
    for i, ev in enumerate(events):
        if ev.start >= duration - tol:
            return f"events.{i}.at: not before the run's end ({duration:g} s), got {ev.start!r}"
        if ev.end is not None and ev.end > duration + tol:
            return f"events.{i}.end: after the run's end ({duration:g} s), got {ev.end!r}"
        if isinstance(ev, TorquePulse) and ev.start + ev.width > duration + tol:
            return f"events.{i}.width: the pulse ends after the run's end ({duration:g} s), got {ev.width!r}"
        if isinstance(ev, TorqueRandom) and ev.bandwidth > 0.5 * control_rate:
            return (f"events.{i}.bandwidth: above half the control rate ({0.5 * control_rate:g} Hz), "
                    f"got {ev.bandwidth!r}")
    for i, a in enumerate(events):
        ra = a.resource()
        if ra is None:
            continue
        for j in range(i):
            b = events[j]
            if b.resource() == ra and _overlap(_interval(a, dt), _interval(b, dt)):
                what = " of ".join(ra) if len(ra) == 2 else ra[0]
                return (f"events.{i}.at: overlaps events.{j} (both change {what} at the same time), "
                        f"got {a.start!r}")
    return None


def is_disturbance(ev: _EventBase) -> bool:
    """True for an external torque disturbance (the events a run's ``disturbance`` metrics pair away)."""
    return isinstance(ev, _Torque)


def without_disturbances(events: Sequence[_EventBase]) -> list[_EventBase]:
    """``events`` less its torque disturbances: the undisturbed twin's event list (the rest in order)."""
    return [e for e in events if not is_disturbance(e)]


def needs_noise(events: Sequence[_EventBase]) -> bool:
    """True when an event raises the encoder noise (the loop must pre-draw it)."""
    return any(isinstance(e, EncoderNoise) for e in events)


# -- reporting ----------------------------------------------------------------
def event_spans(scenario: object) -> list[tuple[float, float | None, str]]:
    """``(t_start, t_end or None, label)`` of each event of a scenario (for recordings)."""
    return [(float(e.start), None if e.t_end() is None else float(e.t_end()), e.name())
            for e in getattr(scenario, "events", ())]


def event_records(scenario: object) -> list[dict[str, object]]:
    """Each event as a JSON-ready dict (metrics ``events`` key): kind, times, label and its keys."""
    out = []
    for i, e in enumerate(getattr(scenario, "events", ())):
        keys = e.model_dump(exclude={"kind", "start", "end", "label"})
        out.append({"index": i, "kind": e.kind, "t_start": e.start, "t_end": e.t_end(), "label": e.name(), **keys})
    return out


# -- compilation --------------------------------------------------------------
def _tick_of(t: float, dt: float) -> int:
    """The first control tick k with k·dt ≥ t."""
    return max(0, int(math.ceil(t / dt - 1e-9)))


class _Setter:
    """One runtime parameter: its nominal value and ``write(loop, v)``, which sets it through its owner."""

    def __init__(self, nominal: float, write: Callable[["ClosedLoop", float], None]) -> None:
        self.nominal = float(nominal)
        self.write = write


class Disturbance:
    """The external torque of a run's torque events, tick by tick: ``dist(k0, k1)`` is shape (k1 - k0, n),
    N·m, held over each tick (a :data:`pantilt_mj.sim.loop.Sampler`, so a windowed run asks for one window
    at a time). Each event is a term on one joint over ticks [a, b), its torque computed once over that
    span (an array) or a constant; a window sums the terms in event order from zero.
    """

    def __init__(self, n: int) -> None:
        self.n = n
        self.terms: list[tuple[int, int, int, np.ndarray | float]] = []

    def add(self, j: int, a: int, b: int, tau: np.ndarray | float) -> None:
        """A term on joint ``j`` over ticks [a, b): ``tau`` N·m, shape (b - a,) or a constant."""
        self.terms.append((j, a, b, tau))

    def __call__(self, k0: int, k1: int) -> np.ndarray:
        out = np.zeros((k1 - k0, self.n))
        for j, a, b, tau in self.terms:
            lo, hi = max(a, k0), min(b, k1)
            if lo < hi:
                out[lo - k0:hi - k0, j] += tau[lo - a:hi - a] if isinstance(tau, np.ndarray) else tau
        return out


class _Compiler:
    """What compiling an event list builds (the actions, the disturbance torques, one setter per parameter
    changed, the value each parameter holds after the events compiled so far) and the run's facts."""

    def __init__(self, plant: "Plant", encoder: "Encoder", ticks: int, dt: float, seed: int, period: float) -> None:
        from .loop import Action

        self.plant, self.encoder, self.ticks, self.dt, self.seed, self.period = plant, encoder, ticks, dt, seed, period
        self.drift_every = max(1, int(round(DRIFT_UPDATE_S / dt)))
        self.actions: list[Action] = []
        self.dist = Disturbance(len(_JOINTS))
        self._setters: dict[tuple[str, ...], _Setter] = {}
        self._current: dict[tuple[str, ...], float] = {}
        self._action = Action

    def tick(self, t: float) -> int:
        return _tick_of(t, self.dt)

    def setter(self, ev: _Change) -> _Setter:
        """The setter of ``ev``'s parameter (one per parameter, shared by every event that changes it)."""
        res = ev.resource()
        if res not in self._setters:
            self._setters[res] = ev.setter(self)
        return self._setters[res]

    def current(self, res: tuple[str, ...], nominal: float) -> float:
        """What parameter ``res`` holds after the events compiled so far (its nominal value before any)."""
        return self._current.get(res, nominal)

    def hold(self, res: tuple[str, ...], v: float) -> None:
        self._current[res] = v

    def act(self, tick: int, s: _Setter, v: float, label: str) -> None:
        """At ``tick`` (dropped when after the run), write ``v`` through ``s``."""
        if tick < self.ticks:
            self.actions.append(self._action(tick=tick, apply=lambda loop, k, s=s, v=float(v): s.write(loop, v),
                                             label=label))

    def add_torque(self, j: int, k0: int, k1: int, tau: np.ndarray | float) -> None:
        """Add ``tau`` (N·m) to joint ``j``'s disturbance over ticks [k0, k1)."""
        self.dist.add(j, k0, k1, tau)

    def restore(self) -> None:
        """The first action (tick -1: the loop applies it at reset): every changed parameter back to nominal."""
        setters = list(self._setters.values())
        if setters:
            def restore(loop: "ClosedLoop", k: int) -> None:
                for s in setters:
                    s.write(loop, s.nominal)

            self.actions.insert(0, self._action(tick=-1, apply=restore, label="nominal parameters"))


def compile_events(
    events: Sequence[_EventBase],
    plant: "Plant",
    encoder: "Encoder",
    ticks: int,
    dt: float,
    seed: int,
    period: float,
) -> tuple[list["Action"], "Disturbance"]:
    """Actions and the disturbance torque (a :class:`Disturbance`) for ``events`` on a run of ``ticks`` ticks.

    Each event compiles itself (its ``compile``); the actions change the plant, the encoder and the
    actuator through their owners (:class:`~pantilt_mj.plant.model.Plant`, :meth:`Encoder.set
    <pantilt_mj.sensing.encoder.Encoder.set>`, :meth:`ClosedLoop.set_torque_limit
    <pantilt_mj.sim.loop.ClosedLoop.set_torque_limit>`) of the loop they are applied to; ``plant`` and
    ``encoder`` give the nominal values. ``period`` is the trajectory's period (for ``torque_sine`` with
    ``period = "trajectory"``). Events after the run (a shortened ``--duration``) are dropped. The first
    action (tick -1: the loop applies it at reset, before the first physics step) restores every parameter
    an event touches to its nominal value, so the loop can be run again.
    """
    c = _Compiler(plant, encoder, ticks, dt, seed, period)
    for i in sorted(range(len(events)), key=lambda i: events[i].start):
        events[i].compile(c, i)
    c.restore()
    return c.actions, c.dist


def _band_limited(rng: np.random.Generator, m: int, dt: float, bandwidth: float, std: float) -> np.ndarray:
    """``m`` samples of zero-mean Gaussian noise with no content above ``bandwidth`` Hz, RMS ``std``."""
    if m < 2:
        return np.zeros(m)
    spec = np.fft.rfft(rng.standard_normal(m))
    f = np.fft.rfftfreq(m, dt)
    spec[f > bandwidth] = 0.0
    spec[0] = 0.0
    x = np.fft.irfft(spec, m)
    rms = float(np.sqrt(np.mean(x**2)))
    return x * (std / rms) if rms > 0 else x
