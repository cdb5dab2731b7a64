"""Scenario files: schema, loading and validation.

A scenario is a TOML file in ``scenarios/``, one experiment per file, its
purpose on line 1 (a comment). Every key is typed and documented here;
unknown keys are errors. :func:`load_scenario` returns a validated
:class:`Scenario` or raises :class:`~pantilt_mj.errors.ScenarioError` with one
line ``FILE: key.path: reason, got VALUE``.
"""

from __future__ import annotations

import difflib
import math
import re
import types
import typing
from pathlib import Path
from typing import Annotated, Literal, Union

import numpy as np
from pydantic import AliasChoices, BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from .. import bounds as B
from ..bounds import bounded, per_joint
from ..control.hybrid import LawConfig
from ..errors import ScenarioError, UserError
from ..names import NAME_RULE, name_problem, shown
from ..sensing.accel import AccelSensorConfig
from ..sensing.encoder import EncoderConfig
from ..sensing.observer import ObserverConfig
from .extends import origin_of, read_table
from ..sim.events import EVENT_KINDS, Event, timeline_problem

__all__ = ["Scenario", "load_scenario", "scenario_from_dict", "Variant", "Check", "format_default"]


def format_default(v: object) -> str:
    """A default as a description writes it: ``true``/``false``, numbers as ``:g``, sequences ``a, b``."""
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, (int, float)):
        return f"{v:g}"
    if isinstance(v, (tuple, list)):
        return ", ".join(format_default(x) for x in v)
    return "none" if v is None else str(v)


def _default(config: type, name: str) -> str:
    """The default of field ``name`` of the dataclass ``config``, formatted: the one source of a documented default."""
    return format_default(config.__dataclass_fields__[name].default)


def _law(name: str) -> str:
    return _default(LawConfig, name)

# A controller's number: bounded in magnitude (a gain, a bound of Φ̂, a margin).
_CtrlFloat = Annotated[float, Field(**B.MAX_CONTROLLER_NUMBER.constraints(signed=True))]
# A diagonal gain: its n entries, or an n×n diagonal matrix.
Gain = Union[list[_CtrlFloat], list[list[_CtrlFloat]]]
_CTRL = B.MAX_CONTROLLER_NUMBER.says()
# Per-joint values, each entry bounded in magnitude by what the key's quantity could physically be.
Inertias, Torques, Dampings = per_joint(B.MAX_INERTIA), per_joint(B.MAX_TORQUE), per_joint(B.MAX_DAMPING)
Stiffnesses, Backlashes, TimeConstants = per_joint(B.MAX_STIFFNESS), per_joint(B.MAX_BACKLASH), \
    per_joint(B.MAX_TIME_CONSTANT)
Ratios, CoggingPeriods, CtrlGains = per_joint(B.MAX_RATIO), per_joint(B.MAX_COGGING_PERIODS), \
    per_joint(B.MAX_CONTROLLER_NUMBER)


def _joints(bound: B.Bound, description: str) -> typing.Any:
    """An optional per-joint key's Field: ``description``, then its bound."""
    return Field(None, description=f"{description}; each entry {bound.says()}")


class _Section(BaseModel):
    """A table of a scenario file. Strict: a number is a TOML number (an integer is fine where a float is
    expected), never a string (``duration = "0.3"``) or a bool; a list is a TOML array."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, validate_default=True, strict=True)


class Simulation(_Section):
    """Run length, control rate and seed."""

    duration: float = bounded(B.MAX_DURATION, 20 * math.pi, "simulated time, s (default 10 periods of eq 42); "
                              f"duration × control_rate {B.MAX_RUN_TICKS.says()}", gt=0)
    control_rate: float = bounded(B.MAX_CONTROL_RATE, 1000.0, "controller rate, Hz; an integer divisor of the "
                                  "physics rate", gt=0)
    seed: int = Field(0, ge=0, description="seed of every random draw (encoder noise, random disturbances)")
    compute_delay_ticks: int = bounded(B.MAX_DELAY_TICKS, 0, "computation delay, control ticks: the torque "
                                       "computed at tick k is applied at tick k + d (zero torque before; default 0)",
                                       ge=0)
    engine: Literal["compiled", "python"] = Field(
        "compiled", description="how the control tick runs: compiled (numba callback, no Python per physics step) "
        "or python (the reference engine; same record to the bit); --engine overrides it (docs/engine.md)")

    @model_validator(mode="after")
    def _one_tick(self) -> "Simulation":
        if self.duration * self.control_rate < 1:
            raise ValueError(f"@duration: shorter than one control tick ({1 / self.control_rate:g} s), "
                             f"got {self.duration:g}")
        problem = run_ticks_problem(self.duration, self.control_rate)
        if problem:
            raise ValueError(f"@duration: {problem}")
        return self


def run_ticks_problem(duration: float, control_rate: float) -> str:
    """Why a run of ``duration`` s at ``control_rate`` Hz is too long to hold (B.MAX_RUN_TICKS), or ""."""
    ticks = duration * control_rate
    if ticks <= B.MAX_RUN_TICKS.limit:
        return ""
    return (f"{duration:g} s is {ticks:.3g} control ticks at {control_rate:g} Hz; a run must be "
            f"{B.MAX_RUN_TICKS.says()}")


class Recording(_Section):
    """What a run records: its Rerun recording (run.rrd, compare.rrd) and, when asked, its record file (record.arrow)."""

    rate_hz: float | None = Field(
        None, gt=0, description="highest rate of anything recorded, Hz: the error and torque panels are decimated "
        "to it, the other panels (250 Hz) and the 3D view (50 Hz) capped at it; the metrics use every tick "
        "(default: the control rate, the paper's recording; docs/long-runs.md)")
    record_file: bool = Field(
        False, description="also write every control tick of the run, every record field and controller signal, "
        "to record.arrow in its run folder (OUT/<scenario>/<variant>/) as the run goes: an Arrow IPC file, one "
        "batch per window of the loop, 8 bytes per column and tick, whatever rate_hz says; --record-file and "
        "--no-record-file override it (docs/recording.md, \"The record file\")")


class _ModelKeys(_Section):
    """The model file and the parameters the analytic model of eq (5)-(6) holds."""

    model: str | None = Field(None, description="MJCF path, relative to the scenario file; default models/pan_tilt.xml")
    J: Inertias | None = _joints(B.MAX_INERTIA, "motor inertia (joint armature), kg·m², per joint")
    Fs: Torques | None = _joints(B.MAX_TORQUE, "static friction (frictionloss), N·m, per joint")
    Fv: Dampings | None = _joints(B.MAX_DAMPING, "viscous friction (damping), N·m·s/rad, per joint")
    m1: float | None = bounded(B.MAX_MASS, None, "pan disk mass, kg", gt=0)
    m2: float | None = bounded(B.MAX_MASS, None, "tilt rod mass, kg", gt=0)
    l1: float | None = bounded(B.MAX_LENGTH, None, "pan radius (tilt pivot), m", gt=0)
    l2: float | None = bounded(B.MAX_LENGTH, None, "tilt rod length, m", gt=0)

    def overrides(self) -> dict[str, object]:
        return {k: v for k, v in self.model_dump(exclude={"model", "q0"}).items() if v is not None}


class Plant(_ModelKeys):
    """The MJCF plant and parameter overrides (models/README.md lists the defaults)."""

    torque_limit: Torques | None = _joints(B.MAX_TORQUE, "actuator limit (ctrlrange), N·m, per joint")
    q0: list[Annotated[float, Field(**B.MAX_ANGLE.constraints(signed=True))]] | None = Field(
        None, min_length=2, max_length=2, description=f"initial joint angles, rad; default q_d(0); each "
        f"{B.MAX_ANGLE.says()}")
    timestep: float | None = Field(None, **B.MIN_TIMESTEP.constraints(), **B.MAX_TIMESTEP.constraints(),
                                   description="physics step, s (default 0.0005); the control period must be a "
                                   f"whole number of steps; {B.MIN_TIMESTEP.says()}, {B.MAX_TIMESTEP.says()}")
    solreffriction: list[Annotated[float, Field(**B.MAX_TIME_CONSTANT.constraints(signed=True))]] | None = Field(
        None, min_length=2, max_length=2, description="dry-friction constraint [time constant s, damping ratio], "
        "every joint (default 0.001, 1; MuJoCo raises the time constant to at least 2 × timestep); each "
        f"{B.MAX_TIME_CONSTANT.says()}")
    solimpfriction: list[Annotated[float, Field(**B.MAX_RATIO.constraints(signed=True))]] | None = Field(
        None, min_length=3, max_length=5, description="dry-friction impedance, MuJoCo's solimp [dmin, dmax, width, "
        "midpoint, power] of the friction constraint, every joint: 0 < dmin, dmax < 1, width > 0, dimensionless "
        f"(default 0.99, 0.999, 0.001, 0.5, 2); each {B.MAX_RATIO.says()}")
    noslip_iterations: int | None = bounded(B.MAX_NOSLIP_ITERATIONS, None, "MuJoCo's noslip post-solver iterations "
                                            "on the friction constraints (default 0: off)", ge=0)
    stiffness: Stiffnesses | None = _joints(
        B.MAX_STIFFNESS, "drive stiffness k between rotor and link, N·m/rad, > 0, per joint (a two-mass joint; "
        "default none: rigid)")
    joint_damping: Dampings | None = _joints(
        B.MAX_DAMPING, "drive damping c between rotor and link, N·m·s/rad, ≥ 0, per joint (needs stiffness; "
        "default 0)")
    backlash: Backlashes | None = _joints(
        B.MAX_BACKLASH, "backlash dead band b of the drive, rad, ≥ 0, per joint (needs stiffness; default 0)")
    actuator_tau_s: TimeConstants | None = _joints(
        B.MAX_TIME_CONSTANT, "current-loop time constant: first-order lag on the command, s, ≥ 0, per joint "
        "(default 0: none)")
    torque_constant_scale: Ratios | None = _joints(
        B.MAX_RATIO, "applied torque / commanded torque (torque-constant error), > 0, per joint (default 1)")
    cogging_amplitude: Torques | None = _joints(
        B.MAX_TORQUE, "cogging torque A of A sin(N q) on the drive joint, N·m, ≥ 0, per joint (default 0: none)")
    cogging_periods: CoggingPeriods | None = _joints(
        B.MAX_COGGING_PERIODS, "cogging periods N per joint revolution, a whole number ≥ 1 where A > 0, per joint")


class Nominal(_ModelKeys):
    """The controller's model of the plant (docs/controllers.md, "what a controller knows"): the model file's
    parameters with these overrides, what a designer believes; each key defaults to the file's value.
    ``[plant]`` overrides, events and a sweep's ``plant_perturbation`` change the plant only; every controller
    reads this model × ``controller.model_scale``."""

    model: str | None = Field(None, description="MJCF path the model is read from, relative to the scenario file; "
                              "default plant.model's file (models/pan_tilt.xml)")


class Trajectory(_Section):
    """The desired trajectory."""

    kind: Literal["paper"] = Field("paper", description="'paper': eq (42)")
    start: Literal["smooth", "printed"] = Field(
        "smooth", description="eq (42) envelope: 'smooth' 1 − e^{−0.6t³} (docs/paper-readings.md) or 'printed' 1 + e^{−0.6t³}")


class Encoder(_Section):
    """Encoder emulation (defaults: pantilt_mj.sensing.encoder.EncoderConfig)."""

    counts_per_rev: int | None = bounded(B.MAX_COUNTS_PER_REV, None, "counts per revolution "
                                         f"(default {_default(EncoderConfig, 'counts_per_rev')})", gt=0)
    noise_counts: float | None = bounded(B.MAX_NOISE_COUNTS, None, "std of additive Gaussian noise, counts "
                                         f"(default {_default(EncoderConfig, 'noise_counts')})", ge=0)
    latency_samples: int | None = bounded(B.MAX_DELAY_TICKS, None, "delay, control ticks "
                                          f"(default {_default(EncoderConfig, 'latency_samples')})", ge=0)
    side: Literal["motor", "link"] | None = Field(
        None, description="which angle the encoder reads: 'motor' (the rotor; default on a compliant plant) or 'link' (default on a rigid one, where both are the same)")


class Observer(_Section):
    """Cascaded high-gain observer, eq (1)-(4) (defaults: pantilt_mj.sensing.observer.ObserverConfig)."""

    beta1: float | None = bounded(B.MAX_OBSERVER_GAIN, None, f"eq (2) (default {_default(ObserverConfig, 'beta1')})",
                                gt=0)
    beta2: float | None = bounded(B.MAX_OBSERVER_GAIN, None, f"eq (2) (default {_default(ObserverConfig, 'beta2')})",
                                gt=0)
    beta3: float | None = bounded(B.MAX_OBSERVER_GAIN, None, f"eq (4) (default {_default(ObserverConfig, 'beta3')})",
                                gt=0)
    beta4: float | None = bounded(B.MAX_OBSERVER_GAIN, None, f"eq (4) (default {_default(ObserverConfig, 'beta4')})",
                                gt=0)
    eps1: float | None = bounded(B.MAX_TIME_CONSTANT, None,
                               f"eq (2), s (default {_default(ObserverConfig, 'eps1')})", gt=0)
    eps2: float | None = bounded(B.MAX_TIME_CONSTANT, None,
                               f"eq (4), s (default {_default(ObserverConfig, 'eps2')})", gt=0)


class Sensing(_Section):
    """Where the controller's q̂̈ comes from, and the acceleration sensor's model (defaults:
    pantilt_mj.sensing.accel.AccelSensorConfig, the ideal sensor)."""

    acceleration: Literal["observer", "sensor"] = Field(
        "observer", description="'observer': the CHGO's q̂̈ (eq 4); 'sensor': MuJoCo's joint acceleration after "
                                "each physics step through the model below (q̂, q̂̇ still from the observer); the "
                                "other keys apply to the sensor only: with 'observer', one set to anything but "
                                "its default is an error")
    noise_density: float | None = bounded(B.MAX_NOISE_DENSITY, None, "sensor white noise, rad/s²/√Hz (default 0)",
                                          ge=0)
    bias: float | None = bounded(B.MAX_ACCELERATION, None, "sensor bias, rad/s² (default 0)", signed=True)
    bandwidth_hz: float | None = bounded(B.MAX_FREQUENCY, None, "first-order lag's corner, Hz (default: unlimited)",
                                         gt=0)
    latency_ticks: int | None = bounded(B.MAX_DELAY_TICKS, None, "control ticks (default 1: the last physics "
                                        "step's q̈)", ge=1)
    quantisation: float | None = bounded(B.MAX_ACCELERATION, None, "rad/s² per step (default 0: none)", ge=0)

    @model_validator(mode="after")
    def _sensor_keys(self) -> "Sensing":
        """A sensor key that would change the sensor, under ``acceleration = "observer"``: an error (it would do
        nothing). One set to its default (what the ideal sensor has: a file written out in full, swept over both
        sources) does nothing either way and passes."""
        if self.acceleration == "sensor":
            return self
        for key in sorted(self.model_fields_set - {"acceleration"}):
            value = getattr(self, key)
            if value is not None and value != AccelSensorConfig.__dataclass_fields__[key].default:
                raise ValueError(f"@{key}: applies to the sensor only (acceleration = \"sensor\"); with "
                                 f"acceleration = \"observer\" it does nothing, got {value!r}")
        return self

    def config_kwargs(self) -> dict[str, object]:
        """The keys set, as :class:`pantilt_mj.sensing.accel.AccelSensorConfig` arguments."""
        kw = {k: v for k, v in self.model_dump(exclude={"acceleration"}).items() if v is not None}
        return {"source": self.acceleration, **kw}


class Controller(_Section):
    """The controller: ``kind`` picks it (docs/controllers.md); the hybrid law's gains (eq 14, 20-25) are
    diagonal entries, defaults eq (43)-(44); a baseline's gains default to the hybrid law's linear feedback."""

    kind: str = Field("hybrid", description="hybrid (the paper's law), repetitive, pd, pid, computed_torque, "
                      "adaptive, dob, afb_classic, or a user's controller 'package.module:Name' (found beside the "
                      "scenario file or installed)")
    Kp: CtrlGains | None = _joints(B.MAX_CONTROLLER_NUMBER, "baselines: proportional gain, N·m/rad "
                                   "(default Kd·Gamma1)")
    Kd: CtrlGains | None = _joints(B.MAX_CONTROLLER_NUMBER, "baselines: derivative gain, N·m·s/rad (default "
                                   "Lambda + kappa·delta0² + K1)")
    Ki: CtrlGains | None = _joints(B.MAX_CONTROLLER_NUMBER, "pid: integral gain, N·m/(rad·s) (default Kd·Gamma2)")
    Ka: CtrlGains | None = _joints(B.MAX_CONTROLLER_NUMBER, "afb_classic: acceleration feedback gain, kg·m² "
                                   "(default J_n, the nominal inertia at q = 0)")
    afb_compensated: bool = Field(True, description="afb_classic: the compensated form τ = (J_n + K_a) a_ref − K_a q̂̈ "
                                  "+ Ĝ + F̂, a_ref = q̈_d + (Kd ė + Kp e)/J_n (default true); false: the "
                                  "uncompensated PD + Ĝ + K_a (q̈_d − q̂̈)")
    model_scale: float = bounded(B.MAX_RATIO, 1.0, "the controller's model is [nominal]'s parameters (masses, "
                                 "inertias, friction) times this factor (model error on top of [nominal]; "
                                 "default 1)", gt=0)
    gravity_compensation: bool = Field(True, description="pd, afb_classic, adaptive: add Ĝ(q̂) of the nominal "
                                       "model (default true)")
    adaptive_regressor: Literal["property4", "full"] = Field(
        "property4", description="adaptive: Slotine-Li's regressor, Property 4's [diag(q̈_r) diag(sgn q̇_r)] with "
        "Φ̂(0) = 0 and Ĝ from the nominal model, or the full eq (5)-(6) regressor (9 identifiable parameters, "
        "Φ̂(0) the nominal model's)")
    dob_time_constant: float | None = bounded(B.MAX_TIME_CONSTANT, None, "dob: time constant of the Q-filter on "
                                              "the disturbance estimate, s (default 2·observer.eps2)", gt=0)
    params: dict[str, object] | None = Field(None, description="a user's controller: its own table, passed as "
                                             "ControllerContext.params")

    @field_validator("kind")
    @classmethod
    def _kind(cls, v: str) -> str:
        from ..control.base import KINDS

        if v in KINDS or re.fullmatch(r"[A-Za-z_][\w.]*:[A-Za-z_]\w*", v):
            return v
        raise ValueError(f"must be one of {', '.join(KINDS)} or 'package.module:Name'")

    Gamma1: Gain | None = Field(None, description=f"eq (14), 1/s (default {_law('Gamma1')}); each entry {_CTRL}")
    Gamma2: Gain | None = Field(None, description=f"eq (14), 1/s² (default {_law('Gamma2')}); each entry {_CTRL}")
    Lambda: Gain | None = Field(None, description=f"eq (21), N·m·s/rad (default {_law('Lambda')}); each entry "
                                f"{_CTRL}")
    K1: Gain | None = Field(None, description=f"eq (22), N·m·s/rad (default {_law('K1')}); each entry {_CTRL}")
    K2: Gain | None = Field(None, description=f"eq (22), N·m·s²/rad (default {_law('K2')}); each entry {_CTRL}")
    Upsilon: Gain | None = Field(None, description="eq (24), J entries then Fs entries "
                                 f"(default {_law('Upsilon')}); each entry {_CTRL}")
    kappa: float | None = bounded(B.MAX_CONTROLLER_NUMBER, None, f"eq (21) (default {_law('kappa')})", ge=0)
    delta0: float | None = bounded(B.MAX_CONTROLLER_NUMBER, None,
                                   f"δ(s) = δ0 + δ1 s of eq (21) (default {_law('delta0')})", ge=0)
    delta1: float | None = bounded(B.MAX_CONTROLLER_NUMBER, None, f"(default {_law('delta1')})", ge=0)
    regressor: Literal["measured", "desired"] | None = Field(
        None, description="W from the observer's estimates ('measured', eq 23) or from q̇_d, q̈_d ('desired'; "
        f"default {_law('regressor')})")
    anti_windup: bool | None = Field(None, description="freeze integral, learning and adaptation while saturated "
                                       f"(default {_law('anti_windup')})")
    phi0: list[_CtrlFloat] | None = Field(None, min_length=4, max_length=4, description="initial Φ̂ = [J1, J2, "
                                          f"Fs1, Fs2], kg·m² and N·m (default {_law('phi0')}); each entry {_CTRL}")
    acc_in_delta: bool | None = Field(None, description="ablation: the acceleration error ë enters ‖Z‖ of eq (20) "
                                      f"in κδ² of eq (21) (default {_law('acc_in_delta')}; as printed, AFB variants only)")
    adaptation_regressor: Literal["measured", "desired"] | None = Field(
        None, description="ablation: W of the adaptation Φ̂̇ = Υ Wᵀ r_h (eq 24) from the estimates or from q̇_d, q̈_d; "
        "default: the same as regressor (which then sets only the feedforward τ_a = W Φ̂)")
    no_afb_feedforward: bool | None = Field(
        None, description="ablation, afb = false only: keep the inertia feedforward, Φ = [J, Fs], W = "
        "[diag(q̈_d) diag(sgn v)] with v as regressor says; no acceleration estimate anywhere "
        f"(default {_law('no_afb_feedforward')})")
    q_filter_hz: float | None = bounded(B.MAX_FREQUENCY, None, "zero-phase low-pass Q-filter on the learning "
                                        "memory's delayed read (eq 22), cutoff Hz; 0 = off "
                                        f"(default {_law('q_filter_hz')}; as printed)", ge=0)
    memory_leak: float | None = Field(None, ge=0, lt=1, description="forgetting of the learning memory (eq 22): the "
                                      "stored value shrinks by the factor (1 − memory_leak) each period; 0 = off "
                                      f"(default {_law('memory_leak')})")
    phi_min: list[_CtrlFloat] | None = Field(None, min_length=4, max_length=4, description="projection of Φ̂ "
                                        "(eq 24): lower bounds [J1, J2, Fs1, Fs2], kg·m² and N·m (default "
                                        f"unbounded); each entry {_CTRL}")
    phi_max: list[_CtrlFloat] | None = Field(None, min_length=4, max_length=4, description="upper bounds of "
                                             "Φ̂, as phi_min (default unbounded)")
    alpha: Literal["auto"] | Annotated[list[_CtrlFloat], Field(min_length=2, max_length=2)] = Field(
        "auto", description="eq (18) bounds, N·m; 'auto' derives them from the plant "
        f"(pantilt_mj.plant.dynamics.alpha_bounds); each entry {_CTRL}")
    alpha_margin: float = bounded(B.MAX_RATIO, 1.5, "margin over max|ϑ| for alpha = 'auto'", ge=1)
    period: Literal["trajectory"] | Annotated[float, Field(gt=0, le=B.MAX_DURATION.limit)] = Field(
        "trajectory", description="the controller's T, s; 'trajectory' uses the trajectory's period; "
        f"{B.MAX_DURATION.says()}")

    @field_validator("Gamma1", "Gamma2", "Lambda", "K1", "K2", "Upsilon")
    @classmethod
    def _diagonal(cls, v: list | None) -> list[float] | None:
        """Diagonal gains: the entries, or a square diagonal matrix (reduced to its entries)."""
        if v is None:
            return v
        if v and isinstance(v[0], list):
            n = len(v)
            if any(len(row) != n for row in v) or any(v[i][j] != 0 for i in range(n) for j in range(n) if i != j):
                raise ValueError("must be a diagonal matrix (or its diagonal entries)")
            v = [v[i][i] for i in range(n)]
        if any(x < 0 for x in v):
            raise ValueError("gains must be non-negative")
        return v

    def law_kwargs(self) -> dict[str, object]:
        keep = ("Gamma1", "Gamma2", "Lambda", "K1", "K2", "Upsilon", "kappa", "delta0", "delta1",
                "regressor", "anti_windup", "phi0", "acc_in_delta", "adaptation_regressor", "no_afb_feedforward",
                "q_filter_hz", "memory_leak", "phi_min", "phi_max")
        return {k: getattr(self, k) for k in keep if getattr(self, k) is not None}


class Variant(_Section):
    """One controller variant to run; ``controller`` overrides the scenario's [controller] keys."""

    afb: bool | None = Field(None, description="the hybrid law (required there): acceleration feedback (the "
                             "paper's law) or not (its comparison); not a key of the other kinds")
    label: str = Field("", description="name in tables and plots")
    controller: Controller | None = Field(None, description="overrides of [controller] for this variant")


class Check(_Section):
    """One expectation on compare.json: the value at ``metric`` lies in [min, max]."""

    metric: str = Field(description="dotted path into compare.json, e.g. 'variants.afb.axes.pan.rms_e_deg', 'ratios.afb.tilt.from_first_event.rms_e_deg', or a list index 'variants.afb.axes.pan.rms_e_deg_per_period.-1'")
    min: float | None = Field(None, description="lowest value that passes (give min, max or both)")
    max: float | None = Field(None, description="highest value that passes")
    why: str = Field("", description="what the check protects")

    @model_validator(mode="after")
    def _bounds(self) -> "Check":
        if self.min is None and self.max is None:
            raise ValueError("needs min or max")
        if self.min is not None and self.max is not None and self.min > self.max:
            raise ValueError(f"min {self.min} > max {self.max}")
        return self


class Expect(_Section):
    """What ``compare --check`` asserts, measured honestly on this plant."""

    status: Literal["completed", "diverged", "failed"] | dict[str, Literal["completed", "diverged", "failed"]] = Field(
        "completed", description="every variant's expected status, or a table by variant name (unlisted: 'completed')")
    checks: list[Check] = Field(default_factory=list, description="[[expect.checks]]: bounds on compare.json values")

    def status_for(self, variant: str) -> str:
        """The status ``variant`` is expected to end with."""
        return self.status if isinstance(self.status, str) else self.status.get(variant, "completed")


class AttributionStep(_Section):
    """One piece of the law: a variant with it added to a smaller law, and the full law's variant without it."""

    piece: str = Field(description="what the piece is, e.g. '(a) inertia feedforward'")
    added: str = Field(description="variant: the piece added to ``added_to``")
    added_to: str = Field("", description="variant the piece is added to (default: attribution.base)")
    removed: str = Field(description="variant: attribution.full with the piece removed")


class Attribution(_Section):
    """How ``compare`` attributes the full law's gain over the base to its pieces.

    Every figure is a ratio over ``base`` (RMS e, worst |e|, RMS τ per axis);
    each step's Δ added = ratio(added) − ratio(added_to), Δ removed =
    ratio(full) − ratio(removed): below 0 the piece lowers the figure.
    """

    base: str = Field("no_afb", description="variant every ratio is over")
    full: str = Field("afb", description="variant with every piece")
    steps: list[AttributionStep] = Field(min_length=1, description="[[attribution.steps]]: one per piece")

    def variants(self) -> list[tuple[str, str]]:
        """(key, variant name) of every variant named here."""
        out = [("attribution.base", self.base), ("attribution.full", self.full)]
        for i, st in enumerate(self.steps):
            out += [(f"attribution.steps.{i}.{k}", getattr(st, k)) for k in ("added", "added_to", "removed")
                    if getattr(st, k)]
        return out


class Compare(_Section):
    """How ``compare`` reports the variants: the baseline of every ratio, and the paper's published figures."""

    baseline: str = Field("no_afb", description="variant every ratio in compare.json and the robustness table is "
                          "over (default no_afb; ratios are left out when the scenario has no such variant)")
    paper_tables: bool = Field(False, description="the paper's published Tables 1-2 beside ours (compare.json's "
                               "'paper', the printed tables' paper columns): for the paper's own experiment "
                               "(default false)")


def _default_variants() -> dict[str, Variant]:
    return {"afb": Variant(afb=True, label="with AFB"), "no_afb": Variant(afb=False, label="without AFB")}


class Scenario(_Section):
    """A whole scenario file."""

    name: str = Field("", description=f"short name, the results' folder OUT/<name>/: {NAME_RULE}; default the "
                      "file's stem")
    description: str = Field("", description="what the experiment asks")
    simulation: Simulation = Field(default_factory=Simulation)
    recording: Recording = Field(default_factory=Recording)
    plant: Plant = Field(default_factory=Plant)
    nominal: Nominal = Field(default_factory=Nominal)
    trajectory: Trajectory = Field(default_factory=Trajectory)
    encoder: Encoder = Field(default_factory=Encoder)
    observer: Observer = Field(default_factory=Observer)
    sensing: Sensing = Field(default_factory=Sensing, description="[sensing]: the acceleration source")
    controller: Controller = Field(default_factory=Controller)
    variants: dict[str, Variant] = Field(default_factory=_default_variants, min_length=1,
                                         description="[variants.NAME]: the controller variants to run")
    expect: Expect = Field(default_factory=Expect)
    compare: Compare = Field(default_factory=Compare, description="[compare]: the baseline of the ratios")
    attribution: Attribution | None = Field(None, description="[attribution]: the attribution table compare prints "
                                            "and writes to compare.json (none by default)")
    events: list[Event] = Field(default_factory=list, description="[[events]]: plant changes, torque disturbances, "
                                "sensor and actuator faults on the run's timeline (pantilt_mj.sim.events)")

    path: Path | None = Field(None, exclude=True, description="(set by the loader)")
    text: str = Field("", exclude=True, description="(set by the loader)")
    origins: dict[str, Path] = Field(default_factory=dict, exclude=True, description="(set by the loader)")
    raw: dict = Field(default_factory=dict, exclude=True, description="(set by the loader)")

    @field_validator("name")
    @classmethod
    def _name(cls, v: str) -> str:
        problem = name_problem(v) if v else ""
        if problem:
            raise ValueError(problem)
        return v

    @field_validator("variants")
    @classmethod
    def _variant_names(cls, v: dict[str, Variant]) -> dict[str, Variant]:
        for name in v:
            problem = name_problem(name)
            if problem:
                raise ValueError(f"variant name {shown(name)} {problem}")
        return v

    def model_path(self) -> Path | None:
        if self.plant.model is None:
            return None
        base = self.path.parent if self.path else Path.cwd()
        return (base / self.plant.model).resolve()

    def file_of(self, key: str) -> Path | None:
        """The file that set the dotted ``key`` (this file, or one it extends); None without a file."""
        return origin_of(self.origins, key, self.path) if self.path else None

    def nominal_model_path(self) -> Path | None:
        """The MJCF the controller's model is read from: ``nominal.model``, else ``plant.model``'s."""
        if self.nominal.model is None:
            return self.model_path()
        base = self.path.parent if self.path else Path.cwd()
        return (base / self.nominal.model).resolve()

    def pick_variant(self, variant: str | None) -> str:
        """``variant``, or the first when None; a one-line ``--variant`` error when the scenario has no such variant."""
        variant = variant or next(iter(self.variants))
        if variant not in self.variants:
            raise UserError(f"--variant: {variant!r} is not in {self.path} (has {', '.join(self.variants)})")
        return variant

    def controller_for(self, variant: str) -> Controller:
        """[controller] with the variant's overrides merged in."""
        v = self.variants[variant]
        if v.controller is None:
            return self.controller
        merged = self.controller.model_dump()
        merged.update({k: x for k, x in v.controller.model_dump(exclude_unset=True).items()})
        return Controller(**merged)

    def reads_acceleration(self, variant: str) -> bool:
        """Whether ``variant``'s controller reads q̂̈, as its metrics.json says: the hybrid law's ``afb`` switch, else
        its kind's declaration (:func:`pantilt_mj.control.base.reads_acceleration`: classic AFB with K_a = 0
        reads it times nothing: no)."""
        from ..control.base import reads_acceleration

        ctl = self.controller_for(variant)
        return bool(self.variants[variant].afb) if ctl.kind == "hybrid" else reads_acceleration(ctl.kind, ctl.Ka)

    @model_validator(mode="after")
    def _timeline(self) -> "Scenario":
        problem = timeline_problem(self.events, self.simulation.duration, self.simulation.control_rate)
        if problem:
            raise ValueError(f"@{problem}")
        return self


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


def _section_keys(raw_loc: tuple) -> list[str]:
    """The keys allowed where an unknown key ``raw_loc`` was found (pydantic's error location)."""
    model: type[BaseModel] | None = Scenario
    item = False  # the next part is a table's name or a list's index, not a key
    for part in raw_loc[:-1]:
        if model is None:
            return []
        if str(part) in EVENT_KINDS:  # the discriminated union's tag: the event kind's table
            from ..sim.events import EVENT_CLASSES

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


def _did_you_mean(raw_loc: tuple) -> str:
    keys = _section_keys(raw_loc)
    key = str(raw_loc[-1])
    close = difflib.get_close_matches(key, keys, n=1, cutoff=0.7)
    if close:
        return f" (did you mean {close[0]!r}?)"
    if len(raw_loc) == 1:  # a section's key at the top level, e.g. `durration = 3` above any [section]
        nested = {f"{sec}.{k}": k for sec in keys for k in _section_keys((sec, key))}
        close = difflib.get_close_matches(key, list(nested.values()), n=1, cutoff=0.7)
        if close:
            where = next(p for p, k in nested.items() if k == close[0])
            return f" (did you mean {where!r}, i.e. {close[0]!r} under [{where.split('.')[0]}]?)"
    return f" (known: {', '.join(keys)})" if keys else ""


def _format(err: ValidationError) -> str:
    """The first problem of a validation error, as one line naming its key."""
    return _problems(err)[0]


def _problems(err: ValidationError) -> list[str]:
    """Every problem of a validation error, one line each naming its key (an unknown key first: a misspelt key is
    also reported as the right one missing)."""
    errors = sorted(err.errors(), key=lambda x: x["type"] != "extra_forbidden")
    # a misspelt key is also reported as the right one missing: say it once, as the misspelling
    meant = set()
    for e in errors:
        if e["type"] == "extra_forbidden":
            m = re.search(r"did you mean '([^']+)'", _did_you_mean(e["loc"]))
            if m:
                meant.add((*_loc(e)[:-1], m.group(1)))
    groups: dict[tuple, list[dict]] = {}
    for e in errors:
        if not (e["type"] == "missing" and tuple(_loc(e)) in meant):
            groups.setdefault(tuple(_loc(e)), []).append(e)
    # a union's alternative that does not fit (a per-joint table is not a list, a gain's entry not a matrix row),
    # beside the one that fits and fails inside it (its entry is too large): say only that problem
    specific = {_union_root(e) for same in groups.values() for e in same if e["type"] not in _ALTERNATIVE}
    for loc in list(groups):
        if all(e["type"] in _ALTERNATIVE for e in groups[loc]) and (
                any(other[:len(loc)] == loc and other != loc for other in groups)
                or all(_union_root(e) is not None and _union_root(e) in specific for e in groups[loc])):
            del groups[loc]
    return [_problem(same) for same in groups.values()]


def _union_root(e: dict) -> tuple | None:
    """The key holding the union whose alternative ``e`` is an error of (None: not in a union)."""
    for i, x in enumerate(e["loc"]):
        if i > 0 and str(x).startswith(_UNION_TAGS):
            return tuple(str(p) for p in e["loc"][:i])
    return None


def _problem(same: list[dict]) -> str:
    """One line for the errors pydantic reports at one location (several for a union's alternatives)."""
    e = same[0]
    parts = _loc(e)
    loc = ".".join(parts)
    msg = e["msg"].removeprefix("Value error, ")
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
        return f"{loc}: unknown key{_did_you_mean(e['loc'])}"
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


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file, including its plant overrides and what it extends
    (:mod:`pantilt_mj.scenario.extends`)."""
    path = Path(path)
    table = read_table(path)
    return scenario_from_dict(table.raw, path, table.text, table.origins)


def scenario_from_dict(raw: dict, path: Path, text: str = "", origins: dict[str, Path] | None = None) -> Scenario:
    """Validate a scenario's TOML table as if read from ``path`` (relative paths resolve beside it);
    ``origins``: dotted key → the file that set it (an extending file's, :func:`read_table`), named in errors."""
    origins = origins or {}
    try:
        return _validated(_plain(raw), path, text, origins)
    except ScenarioError as exc:
        body = str(exc).removeprefix(f"{path}: ")
        f = origin_of(origins, body.partition(": ")[0], path)
        if f == path:
            raise
        raise ScenarioError(f"{f}: {body}", *exc.args[1:]) from None


def _plain(v: object) -> object:
    """A table as TOML would give it: numpy scalars as Python numbers, tuples as lists (the schema is strict; a
    sweep or a tuner builds tables in code). Anything else as it is: a string stays a string."""
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, np.generic):
        return v.item()
    return v


def _validated(raw: dict, path: Path, text: str, origins: dict[str, Path]) -> Scenario:
    try:
        sc = Scenario(**raw)
    except ValidationError as exc:
        problems = [f"{path}: {m}" for m in _problems(exc)]
        raise ScenarioError(problems[0], problems) from None
    sc.path, sc.text, sc.origins, sc.raw = path, text, origins, raw
    if not sc.name:
        problem = name_problem(path.stem)
        if problem:
            raise ScenarioError(f"{path}: name: the default, the file's stem {shown(path.stem)}, {problem}; "
                                "set name = \"...\"")
        sc.name = path.stem
    if isinstance(sc.expect.status, dict):
        for name in sc.expect.status:
            if name not in sc.variants:
                raise ScenarioError(f"{path}: expect.status.{name}: no such variant (has {', '.join(sc.variants)})")
    if sc.attribution is not None:
        for key, name in sc.attribution.variants():
            if name not in sc.variants:
                raise ScenarioError(f"{path}: {key}: no such variant (has {', '.join(sc.variants)}), got {name!r}")
    if "baseline" in sc.compare.model_fields_set and sc.compare.baseline not in sc.variants:
        raise ScenarioError(f"{path}: compare.baseline: no such variant (has {', '.join(sc.variants)}), "
                            f"got {sc.compare.baseline!r}")
    for name in sc.variants:
        try:
            cc = sc.controller_for(name)
        except ValidationError as exc:
            raise ScenarioError(f"{path}: variants.{name}.controller.{_format(exc)}") from None
        own = sc.variants[name].controller
        if cc.kind == "hybrid" and sc.variants[name].afb is None:
            raise ScenarioError(f"{path}: variants.{name}.afb: required key missing (true or false for the hybrid law)")
        if cc.kind != "hybrid" and sc.variants[name].afb is not None:
            raise ScenarioError(f"{path}: variants.{name}.afb: not a key of controller kind {cc.kind!r} "
                                f"(reads_acceleration says what it reads)")
        for where, table in ((f"variants.{name}.controller", own), ("controller", sc.controller)):
            if table is not None and (table is own or own is None or "kind" not in own.model_fields_set):
                _kind_problem(path, where, cc.kind, table)
    _unread_problem(path, sc)
    mp = sc.model_path()
    if mp is not None and not mp.is_file():
        raise ScenarioError(f"{path}: plant.model: file not found, got {sc.plant.model!r}")
    mp = sc.nominal_model_path()
    if sc.nominal.model is not None and not mp.is_file():
        raise ScenarioError(f"{path}: nominal.model: file not found, got {sc.nominal.model!r}")
    return sc


def _kind_problem(path: Path, where: str, kind: str, table: Controller) -> None:
    """A key set in ``table`` that the controller ``kind`` does not read: ScenarioError naming it."""
    from ..control.base import kind_keys

    extra = sorted(table.model_fields_set - kind_keys(kind) - {"kind"})
    if extra:
        raise ScenarioError(f"{path}: {where}.{extra[0]}: not a key of controller kind {kind!r} "
                            f"(it reads: {', '.join(sorted(kind_keys(kind)))})")


def _unread_problem(path: Path, sc: Scenario) -> None:
    """A ``[controller]`` key that no variant's kind reads (every variant sets a kind of its own that does not
    read it): ScenarioError naming it."""
    from ..control.base import kind_keys

    kinds = sorted({sc.controller_for(n).kind for n in sc.variants})
    read = set().union(*(kind_keys(k) for k in kinds))
    extra = sorted(sc.controller.model_fields_set - read - {"kind"})
    if extra:
        raise ScenarioError(f"{path}: controller.{extra[0]}: not a key of any variant's controller kind "
                            f"({', '.join(repr(k) for k in kinds)})")


def wrap(path: Path | None, exc: UserError) -> ScenarioError:
    """A user error raised while building a scenario's objects, prefixed with the file name."""
    msg = str(exc)
    return ScenarioError(msg if msg.startswith(f"{path}:") else f"{path}: {msg}")
