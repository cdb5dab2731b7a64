"""Scenario events on a timeline: plant changes, torque disturbances, sensor and actuator faults.

A scenario's ``[[events]]`` list holds one table per event, told apart by its
``kind`` (a pydantic discriminated union, :data:`Event`). Every event has a
``at`` time (s, run time; ``start`` is accepted as an alias) and, where it
applies, an ``end``. Before a run,
:func:`compile_events` turns the list into what the loop
(:class:`~pantilt_mj.sim.loop.ClosedLoop`) executes:

* **actions** (:class:`~pantilt_mj.sim.loop.Action`), applied in Python at the
  control tick an event falls on, before that tick's first physics step: plant
  changes (``dof_armature``, ``dof_frictionloss``, ``dof_damping``, the tilt
  body's mass properties), encoder faults (the encoder's ``params`` vector)
  and actuator faults (the law's ``G_TAUMAX`` row and ``actuator_ctrlrange``);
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
  After an inertial change (armature, payload) ``mj_setConst`` recomputes the
  model's derived constants (``dof_invweight0``, which sets the softness of
  the dry-friction constraint, ``body_subtreemass``, ...) on scratch data.
* ``payload``: a point mass at the tilt rod's tip (distance l2 from the tilt
  pivot, on the rod's axis), e.g. a heavier camera: the tilt body's mass,
  centre of mass and inertia about the new centre of mass change consistently
  (parallel-axis theorem); the rod's axial inertia is unchanged.
* torques (``torque_sine``, ``torque_step``, ``torque_pulse``,
  ``torque_random``): added to the joint torque over [start, end) (default:
  to the end of the run). ``torque_random`` is Gaussian noise band-limited to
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

import copy
import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Annotated, Literal, Union

import numpy as np
from pydantic import AliasChoices, BaseModel, ConfigDict, Field, model_validator

if TYPE_CHECKING:  # pragma: no cover
    import mujoco

    from ..sensing.encoder import Encoder
    from ..control.hybrid import HybridLaw
    from .loop import Action

__all__ = [
    "DRIFT_UPDATE_S", "Event", "EVENT_KINDS", "compile_events", "event_spans", "event_records",
    "timeline_problem", "needs_noise", "located",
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
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, validate_default=True)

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


def _fmt(x: float) -> str:
    return f"{x:g}"


# -- plant changes ------------------------------------------------------------
class _PlantChange(_EventBase):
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

    def _what(self) -> str:  # pragma: no cover - overridden
        return self.kind  # type: ignore[attr-defined]


class _JointParamChange(_PlantChange):
    joint: Joint = Field(description="the joint")
    scale: float | None = Field(None, ge=0, description="new value as a multiple of the nominal value (give value or scale)")

    _unit = ""

    @model_validator(mode="after")
    def _one_of(self) -> "_JointParamChange":
        if (self.value is None) == (self.scale is None):  # type: ignore[attr-defined]
            raise located("value", f"give exactly one of value and scale, got value = {self.value!r}, "  # type: ignore[attr-defined]
                                   f"scale = {self.scale!r}")
        return self

    def resource(self) -> tuple[str, ...]:
        return (self.kind, self.joint)  # type: ignore[attr-defined]

    def _what(self) -> str:
        v = f"×{_fmt(self.scale)}" if self.scale is not None else f"{_fmt(self.value)} {self._unit}"  # type: ignore[attr-defined]
        return f"{self.kind} {self.joint} → {v}"  # type: ignore[attr-defined]


class MotorInertia(_JointParamChange):
    """Motor inertia J (MuJoCo dof_armature) of one joint changes; a step without end is permanent."""

    kind: Literal["motor_inertia"]
    value: float | None = Field(None, ge=0, description="kg·m², new motor inertia (armature)")
    _unit = "kg·m²"


class StaticFriction(_JointParamChange):
    """Static (dry) friction Fs (MuJoCo dof_frictionloss) of one joint changes; a step without end is permanent."""

    kind: Literal["static_friction"]
    value: float | None = Field(None, ge=0, description="N·m, new static friction (frictionloss)")
    _unit = "N·m"


class ViscousFriction(_JointParamChange):
    """Viscous friction Fv (MuJoCo dof_damping) of one joint changes; a step without end is permanent."""

    kind: Literal["viscous_friction"]
    value: float | None = Field(None, ge=0, description="N·m·s/rad, new viscous friction (damping)")
    _unit = "N·m·s/rad"


class Payload(_PlantChange):
    """A point mass appears at the tilt rod's tip (a heavier camera): the tilt body's mass, centre of mass and
    inertia change together (parallel axes); a step without end is permanent."""

    kind: Literal["payload"]
    mass: float = Field(gt=0, description="kg, point mass added at the tilt rod's tip (distance l2 from the pivot)")

    def resource(self) -> tuple[str, ...]:
        return ("payload",)

    def _what(self) -> str:
        return f"payload +{_fmt(self.mass)} kg at the tilt tip"


# -- torque disturbances ----------------------------------------------------
class _Torque(_EventBase):
    joint: Joint = Field(description="the joint")


class TorqueSine(_Torque):
    """A sinusoidal external torque: amplitude · sin(2π t / period + phase), t the run time; end default: the run's end."""

    kind: Literal["torque_sine"]
    amplitude: float = Field(description="N·m")
    period: Literal["trajectory"] | Annotated[float, Field(gt=0)] = Field(
        "trajectory", description="s; 'trajectory': the desired trajectory's period (2π s for eq 42)")
    phase: float = Field(0.0, description="rad")

    def describe(self) -> str:
        p = "T" if self.period == "trajectory" else f"{_fmt(self.period)} s"
        return f"sine {_fmt(self.amplitude)} N·m, period {p}, on {self.joint}"


class TorqueStep(_Torque):
    """A constant external torque from start; end default: the run's end."""

    kind: Literal["torque_step"]
    value: float = Field(description="N·m")

    def describe(self) -> str:
        return f"step {_fmt(self.value)} N·m on {self.joint}"


class TorquePulse(_Torque):
    """A rectangular torque pulse of ``width`` seconds (a knock); no end key."""

    kind: Literal["torque_pulse"]
    value: float = Field(description="N·m")
    width: float = Field(gt=0, description="s, pulse length (at least one control tick is applied)")

    @model_validator(mode="after")
    def _no_end(self) -> "TorquePulse":
        if self.end is not None:
            raise located("end", f"not used by torque_pulse (it lasts width = {self.width:g} s), got {self.end!r}")
        return self

    def t_end(self) -> float:
        return self.start + self.width

    def describe(self) -> str:
        return f"pulse {_fmt(self.value)} N·m for {_fmt(self.width)} s on {self.joint}"


class TorqueRandom(_Torque):
    """Band-limited Gaussian torque noise; end default: the run's end."""

    kind: Literal["torque_random"]
    std: float = Field(gt=0, description="N·m, RMS over the event's window")
    bandwidth: float = Field(gt=0, description="Hz, highest frequency kept (at most half the control rate)")
    seed: int | None = Field(None, ge=0, description="seed of this event's draw (default: from simulation.seed and the event's index)")

    def describe(self) -> str:
        return f"random {_fmt(self.std)} N·m RMS, ≤ {_fmt(self.bandwidth)} Hz, on {self.joint}"


# -- sensor faults ------------------------------------------------------------
class _EncoderFault(_EventBase):
    def resource(self) -> tuple[str, ...]:
        return (self.kind,)  # type: ignore[attr-defined]


class EncoderDropout(_EncoderFault):
    """The encoder reading is held at its last value (both joints); end default: the run's end."""

    kind: Literal["encoder_dropout"]

    def describe(self) -> str:
        return "encoder dropout (reading held)"


class EncoderGlitch(_EncoderFault):
    """A wrong-count burst: ``counts`` added to both joints' counts; end default: one control tick."""

    kind: Literal["encoder_glitch"]
    counts: int = Field(description="counts added to the count (nonzero; 2π/counts_per_rev rad each)")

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
    noise_counts: float = Field(ge=0, description="counts, std of the additive Gaussian noise during the event")

    def describe(self) -> str:
        return f"encoder noise {_fmt(self.noise_counts)} counts std"


class EncoderResolution(_EncoderFault):
    """The encoder's resolution changes; permanent without end."""

    kind: Literal["encoder_resolution"]
    counts_per_rev: int = Field(gt=0, description="counts per revolution during the event")

    def describe(self) -> str:
        return f"encoder {self.counts_per_rev} counts/rev"


# -- actuator faults ----------------------------------------------------------
class TorqueLimit(_EventBase):
    """The actuator's torque limit of one joint is reduced (law saturation and ctrlrange together); permanent without end."""

    kind: Literal["torque_limit"]
    joint: Joint = Field(description="the joint")
    value: float | None = Field(None, gt=0, description="N·m, the limit during the event (give value or scale)")
    scale: float | None = Field(None, gt=0, description="the limit as a multiple of the nominal one")

    @model_validator(mode="after")
    def _one_of(self) -> "TorqueLimit":
        if (self.value is None) == (self.scale is None):
            raise located("value", f"give exactly one of value and scale, got value = {self.value!r}, scale = {self.scale!r}")
        return self

    def resource(self) -> tuple[str, ...]:
        return ("torque_limit", self.joint)

    def describe(self) -> str:
        v = f"×{_fmt(self.scale)}" if self.scale is not None else f"{_fmt(self.value)} N·m"
        return f"torque limit {self.joint} → {v}"


EVENT_CLASSES = (MotorInertia, StaticFriction, ViscousFriction, Payload, TorqueSine, TorqueStep, TorquePulse,
                 TorqueRandom, EncoderDropout, EncoderGlitch, EncoderNoise, EncoderResolution, TorqueLimit)
EVENT_KINDS: tuple[str, ...] = tuple(c.model_fields["kind"].annotation.__args__[0] for c in EVENT_CLASSES)

Event = Annotated[
    Union[MotorInertia, StaticFriction, ViscousFriction, Payload, TorqueSine, TorqueStep, TorquePulse,
          TorqueRandom, EncoderDropout, EncoderGlitch, EncoderNoise, EncoderResolution, TorqueLimit],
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
    """Writes one runtime parameter; knows its nominal value."""

    def __init__(self, nominal: float, write) -> None:  # noqa: ANN001
        self.nominal = float(nominal)
        self.write = write


def _payload_writer(model: "mujoco.MjModel", scratch: "mujoco.MjData"):  # noqa: ANN202
    import mujoco

    from ..errors import ModelError

    b = model.body("tilt_link").id
    m2 = float(model.body_mass[b])
    ipos = np.array(model.body_ipos[b], dtype=float)
    inertia = np.array(model.body_inertia[b], dtype=float)
    if not np.allclose(model.body_iquat[b], [1.0, 0.0, 0.0, 0.0]) or not np.allclose(ipos[1:], 0.0):
        raise ModelError("events: payload needs the tilt rod along its body's x axis (identity inertial frame)")
    half = ipos[0]  # centre of mass of the rod at l2/2; the tip at l2 = 2·half

    def write(mp: float) -> None:
        M = m2 + mp
        c = (m2 * half + mp * 2.0 * half) / M
        d_rod, d_tip = half - c, 2.0 * half - c
        across = inertia[1] + m2 * d_rod**2 + mp * d_tip**2  # parallel axes, about the new centre of mass
        model.body_mass[b] = M
        model.body_ipos[b] = [c, 0.0, 0.0]
        model.body_inertia[b] = [inertia[0], across, inertia[2] + m2 * d_rod**2 + mp * d_tip**2]
        mujoco.mj_setConst(model, scratch)

    return write


def compile_events(
    events: Sequence[_EventBase],
    model: "mujoco.MjModel",
    law: "HybridLaw",
    encoder: "Encoder",
    ticks: int,
    dt: float,
    seed: int,
    period: float,
) -> tuple[list["Action"], "Disturbance"]:
    """Actions and the disturbance torque (a :class:`Disturbance`) for ``events`` on a run of ``ticks`` ticks.

    ``period`` is the trajectory's period (for ``torque_sine`` with
    ``period = "trajectory"``). Events after the run (a shortened
    ``--duration``) are dropped. The first action (tick -1: the loop applies it
    at reset, before the first physics step) restores every parameter an
    event touches to its nominal value, so the loop can be run again.
    """
    import mujoco

    from ..sensing.encoder import ENC_CPR, ENC_HOLD, ENC_NOISE, ENC_OFFSET
    from ..control.hybrid import G_TAUMAX
    from .loop import Action

    n = len(_JOINTS)
    dist = Disturbance(n)
    from ..plant.model import drive_joint

    dadr = {j: int(model.joint(drive_joint(model, j)).dofadr[0]) for j in _JOINTS}  # J, Fs, Fv live on the drive
    uadr = {j: int(model.actuator(j).id) for j in _JOINTS}
    scratch = mujoco.MjData(model)
    setters: dict[tuple[str, ...], _Setter] = {}

    def true_update(loop: object, field: str, j: str, v: float) -> None:
        tp = None if loop is None else loop.true_params
        if tp is not None:
            vals = list(getattr(tp, field))
            vals[_JOINTS.index(j)] = float(v)
            # a copy with one field replaced; PlantParams' validation (~0.4 ms) is skipped: v is a
            # validated, non-negative event value, and a drift writes it every 10 ms
            new = copy.copy(tp)
            object.__setattr__(new, field, tuple(vals))
            loop.true_params = new

    def setter(res: tuple[str, ...]) -> _Setter:
        if res in setters:
            return setters[res]
        kind = res[0]
        if kind in ("motor_inertia", "static_friction", "viscous_friction"):
            arr = {"motor_inertia": model.dof_armature, "static_friction": model.dof_frictionloss,
                   "viscous_friction": model.dof_damping}[kind]
            field = {"motor_inertia": "J", "static_friction": "Fs", "viscous_friction": "Fv"}[kind]
            j = res[1]
            a = dadr[j]
            inertial = kind == "motor_inertia"

            def write(v: float, loop: object = None, arr=arr, a=a, j=j, field=field, inertial=inertial) -> None:  # noqa: ANN001
                arr[a] = v
                if inertial:
                    mujoco.mj_setConst(model, scratch)
                true_update(loop, field, j, v)

            s = _Setter(arr[a], write)
        elif kind == "payload":
            pw = _payload_writer(model, scratch)
            s = _Setter(0.0, lambda v, loop=None: pw(v))
        elif kind == "torque_limit":
            j = res[1]
            ji, u = _JOINTS.index(j), uadr[j]

            def write(v: float, loop: object = None, ji=ji, u=u) -> None:  # noqa: ANN001
                law.gains[G_TAUMAX, ji] = v
                model.actuator_ctrlrange[u] = (-v, v)

            s = _Setter(law.gains[G_TAUMAX, ji], write)
        else:
            idx = {"encoder_dropout": ENC_HOLD, "encoder_glitch": ENC_OFFSET, "encoder_noise": ENC_NOISE,
                   "encoder_resolution": ENC_CPR}[kind]
            nominal = {"encoder_dropout": 0.0, "encoder_glitch": 0.0,
                       "encoder_noise": float(encoder.config.noise_counts),
                       "encoder_resolution": float(encoder.config.counts_per_rev)}[kind]

            def write(v: float, loop: object = None, idx=idx) -> None:  # noqa: ANN001
                encoder.params[idx] = v

            s = _Setter(nominal, write)
        setters[res] = s
        return s

    actions: list[Action] = []

    def act(tick: int, s: _Setter, v: float, label: str) -> None:
        if tick < ticks:
            actions.append(Action(tick=tick, apply=lambda loop, k, s=s, v=float(v): s.write(v, loop), label=label))

    order = sorted(range(len(events)), key=lambda i: events[i].start)
    current: dict[tuple[str, ...], float] = {}
    drift_every = max(1, int(round(DRIFT_UPDATE_S / dt)))
    for i in order:
        ev = events[i]
        label = ev.name()
        k0 = _tick_of(ev.start, dt)
        res = ev.resource()
        if res is None:  # a torque: into the disturbance array
            j = _JOINTS.index(ev.joint)  # type: ignore[attr-defined]
            end = ev.t_end()
            k1 = ticks if end is None else min(ticks, _tick_of(end, dt))
            if isinstance(ev, TorquePulse):
                k1 = min(ticks, max(k1, k0 + 1))
            if k1 <= k0:
                continue
            if isinstance(ev, TorqueSine):
                P = period if ev.period == "trajectory" else float(ev.period)
                dist.add(j, k0, k1, lambda k, a=ev.amplitude, P=P, ph=ev.phase: a * np.sin(2.0 * np.pi * (k * dt) / P + ph))
            elif isinstance(ev, (TorqueStep, TorquePulse)):
                dist.add(j, k0, k1, lambda k, v=ev.value: v)
            elif isinstance(ev, TorqueRandom):
                ss = np.random.SeedSequence([ev.seed]) if ev.seed is not None else np.random.SeedSequence([seed, i, 7])
                x = _band_limited(np.random.default_rng(ss), k1 - k0, dt, ev.bandwidth, ev.std)
                dist.add(j, k0, k1, lambda k, x=x, k0=k0: x[k - k0])
            continue
        s = setter(res)
        before = current.get(res, s.nominal)
        if isinstance(ev, (MotorInertia, StaticFriction, ViscousFriction, TorqueLimit)):
            target = ev.value if ev.value is not None else ev.scale * s.nominal
        elif isinstance(ev, Payload):
            target = ev.mass
        elif isinstance(ev, EncoderDropout):
            target = 1.0
        elif isinstance(ev, EncoderGlitch):
            target = float(ev.counts)
        elif isinstance(ev, EncoderNoise):
            target = ev.noise_counts
        elif isinstance(ev, EncoderResolution):
            target = float(ev.counts_per_rev)
        else:  # pragma: no cover - every kind is handled above
            raise AssertionError(ev.kind)
        if isinstance(ev, _PlantChange) and ev.profile == "drift":
            k1 = _tick_of(ev.end, dt)  # type: ignore[arg-type]
            span = max(k1 - k0, 1)
            for k in range(k0, k1, drift_every):
                act(k, s, before + (target - before) * (k - k0) / span, label)
            act(k1, s, target, label)
            current[res] = target
        else:
            act(k0, s, target, label)
            end = ev.t_end()
            if isinstance(ev, EncoderGlitch) and end is None:
                act(k0 + 1, s, before, label)
                current[res] = before
            elif end is not None:
                act(max(_tick_of(end, dt), k0 + 1), s, before, label)
                current[res] = before
            else:
                current[res] = target
    if setters:
        def restore(loop: object, k: int) -> None:
            for s in setters.values():
                s.write(s.nominal, loop)
        actions.insert(0, Action(tick=-1, apply=restore, label="nominal parameters"))
    return actions, dist


class Disturbance:
    """The external torque of a run's torque events, tick by tick: ``dist(k0, k1)`` is shape (k1 - k0, n),
    N·m, held over each tick (a :data:`pantilt_mj.sim.loop.Sampler`).

    Each event is a term on one joint over ticks [a, b): a function of the ticks (an int array),
    summed in event order from zero; a random torque's samples are drawn once, over its whole span.
    """

    def __init__(self, n: int) -> None:
        self.n = n
        self.terms: list[tuple[int, int, int, Callable[[np.ndarray], np.ndarray | float]]] = []

    def add(self, j: int, a: int, b: int, value: Callable[[np.ndarray], np.ndarray | float]) -> None:
        """A term on joint ``j`` over ticks [a, b): ``value(k)`` N·m at ticks ``k``."""
        self.terms.append((j, a, b, value))

    def __call__(self, k0: int, k1: int) -> np.ndarray:
        out = np.zeros((k1 - k0, self.n))
        for j, a, b, value in self.terms:
            lo, hi = max(a, k0), min(b, k1)
            if lo < hi:
                out[lo - k0:hi - k0, j] += value(np.arange(lo, hi))
        return out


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
