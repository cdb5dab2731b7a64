"""Sweep files: schema, validation and expansion into points.

A sweep file (TOML, ``sweeps/``) names a base scenario and the axes to vary::

    base = "../scenarios/paper.toml"      # relative to the sweep file
    variants = ["afb", "no_afb"]          # default: every variant of the base
    baseline = "no_afb"                   # ratios are variant / baseline
    seeds = 32                            # or a list, e.g. [0, 1, 7]
    plant_perturbation = 0.10             # each plant parameter within ±10 % of nominal (or an axis
                                          # with key = "plant_perturbation": the fraction swept)
    record = [0]                          # point ids to record (.rrd)

    [[axes]]                              # a grid axis: its values
    key = "observer.eps1"                 # any scenario key by its dotted path
    values = [0.002, 0.005, 0.01]

    [[axes]]                              # a random axis: ``count`` draws
    key = ["controller.Upsilon.0", "controller.Upsilon.1"]   # tied keys: one value
    name = "Upsilon_J"
    range = [1.0, 100.0]
    distribution = "loguniform"
    count = 4

Axes combine as a Cartesian product; a *point* is one combination, run with
every seed and every variant. Random axes are drawn once for the sweep
(seeded by ``axes_seed``), so every seed and variant sees the same values and
the statistics stay paired. A point's plant perturbation is drawn from its
seed alone: the same seed gives the same plant at every point and for every
variant (common random numbers).

Every point's scenario is built (the base file's TOML table with the point's
overrides) and validated by :class:`pantilt_mj.scenario.schema.Scenario` before
anything runs; a bad sweep file is one :class:`~pantilt_mj.errors.UserError`
line ``FILE: key.path: reason``.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Literal, Union

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, StrictInt, ValidationError, model_validator

from ..errors import ScenarioError, UserError
from ..reading import read_text
from ..plant.model import JOINTS, load_model, read_params
from ..scenario.extends import read_table
from ..scenario.schema import Scenario, _format, scenario_from_dict, wrap

__all__ = ["Axis", "SweepFile", "Point", "Sweep", "load_sweep", "MAX_RUNS", "grid_size", "PERTURBED",
           "perturbation_columns", "key_unit", "perturbed_plant"]

# Plant parameters the perturbation draws, in draw order (per-joint ones per joint).
PERTURBED = ("J", "Fs", "Fv", "m1", "m2", "l1", "l2")
_PER_JOINT = ("J", "Fs", "Fv")
# An axis key that is the sweep's own perturbation fraction (not a scenario key): each value draws the
# same seed's directions, scaled (common random numbers), so the model error grows along the axis.
PERTURBATION_AXIS = "plant_perturbation"
_PERTURB_STREAM = 0x5EED  # the perturbation's random stream, independent of the encoder's and the events'
_AXES_STREAM = 0xA4E5
MAX_RUNS = 100_000  # runs (points × seeds × variants) a sweep may have without --yes
MAX_RUNS_EVER = 10_000_000  # ... and with it (the expanded point list is held in memory, ~1 KB a run)


# Per-axis scalar columns ``<axis>_<name>`` of a store's rows, taken from a run's metrics (sweep.store's schema).
METRICS = ("worst_e_deg", "rms_e_deg", "rms_tau", "chatter_tau", "last_period_rms_e_deg",
           "J_hat", "Fs_hat", "J_true", "Fs_true", "saturation_fraction",
           "disturbance_rms_e_deg", "disturbance_worst_e_deg", "disturbance_rms_tau")
#: a row's own columns besides the axes' and the drawn plant's (sweep.store's schema holds their types)
ROW_FIELDS = ("point", "seed", "variant", "status", "reason", "t_end", "wall_s", "point_wall_s")


def perturbation_columns() -> list[str]:
    """Column names of the drawn plant values: ``plant.J.pan`` … ``plant.l2``."""
    return [f"plant.{p}.{j}" for p in _PER_JOINT for j in JOINTS] + [f"plant.{p}" for p in PERTURBED[3:]]


# the unit symbols the scenario schema's descriptions use ("eq (2), s", "motor inertia, kg·m², per joint")
_UNITS = {"s", "Hz", "kg", "m", "rad", "counts", "N·m", "kg·m²", "N·m·s/rad", "N·m/rad", "N·m·s²/rad", "1/s", "1/s²"}


def key_unit(key: str) -> str:
    """The unit of a dotted scenario key, read from the scenario schema's field description ("" if none):
    ``observer.eps1`` → "s", ``controller.Upsilon.0`` → "" (eq 24's gain has mixed units), ``plant.J`` → "kg·m²"."""
    from pydantic import BaseModel

    from ..sim.events import EVENT_CLASSES

    models: list[type[BaseModel]] = [Scenario]
    desc, prev = None, ""
    for part in key.split("."):
        if part.isdigit() or prev == "variants":  # a list index, a variant's name
            prev = part
            continue
        fields = [f for m in models for name, f in m.model_fields.items()
                  if part == name or part in getattr(f.validation_alias, "choices", ())]
        if not fields:
            return ""
        desc, prev = fields[0].description or "", part
        args = [fields[0].annotation, *getattr(fields[0].annotation, "__args__", ())]
        nested = [a for t in args for a in (t, *getattr(t, "__args__", ()))]
        models = list(EVENT_CLASSES) if part == "events" else \
            [t for t in nested if isinstance(t, type) and issubclass(t, BaseModel)]
    text = re.sub(r"\([^)]*\)", "", desc or "")
    return next((u for u in (x.strip() for x in re.split(r"[,;]", text)) if u in _UNITS), "")


Scalar = Union[bool, int, float, str]
Value = Union[Scalar, list[Scalar], list[list[float]]]


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class Axis(_Section):
    """One swept key: its ``values`` (a grid axis), or ``count`` draws from ``distribution`` over ``range``."""

    key: str | Annotated[list[str], Field(min_length=1)] = Field(
        description="dotted scenario key, e.g. 'observer.eps1', 'controller.Upsilon.0', 'events.0.at'; "
                    "a list of keys ties them to one value; 'plant_perturbation' sweeps the sweep's own "
                    "perturbation fraction")
    name: str = Field("", description="column name; default the key (keys joined by '+')")
    values: list[Value] | None = Field(None, description="the values of a grid axis")
    range: Annotated[list[float], Field(min_length=2, max_length=2)] | None = Field(
        None, description="[low, high] of a random axis; for 'normal', mean ± 2σ")
    distribution: Literal["uniform", "loguniform", "normal"] | None = Field(
        None, description="the random axis's distribution")
    count: int | None = Field(None, gt=0, description="number of draws of a random axis")

    @model_validator(mode="after")
    def _one_kind(self) -> "Axis":
        grid = self.values is not None
        rand = [x is not None for x in (self.range, self.distribution, self.count)]
        if grid and any(rand):
            raise ValueError("give values, or range + distribution + count, not both")
        if not grid and not all(rand):
            raise ValueError("needs values, or range + distribution + count")
        if grid and not self.values:
            raise ValueError("values: empty axis")
        if self.range is not None:
            lo, hi = self.range
            if not lo < hi:
                raise ValueError(f"range: low must be below high, got {self.range}")
            if self.distribution == "loguniform" and lo <= 0:
                raise ValueError(f"range: loguniform needs a positive low, got {lo}")
        return self

    @property
    def keys(self) -> list[str]:
        return [self.key] if isinstance(self.key, str) else list(self.key)

    @property
    def column(self) -> str:
        return self.name or "+".join(self.keys)

    def draw(self, rng: np.random.Generator) -> list[float]:
        """The random axis's ``count`` values, sorted (a grid axis returns its values)."""
        if self.values is not None:
            return list(self.values)
        lo, hi = self.range  # type: ignore[misc]
        if self.distribution == "uniform":
            x = rng.uniform(lo, hi, self.count)
        elif self.distribution == "loguniform":
            x = np.exp(rng.uniform(math.log(lo), math.log(hi), self.count))
        else:
            x = rng.normal((lo + hi) / 2, (hi - lo) / 4, self.count)
        return [float(v) for v in np.sort(x)]


class SweepFile(_Section):
    """A whole sweep file."""

    base: str = Field(description="the base scenario, relative to the sweep file")
    description: str = Field("", description="what the sweep asks")
    variants: Annotated[list[str], Field(min_length=1)] | None = Field(
        None, description="variants to run at every point (default: all of the base scenario's)")
    baseline: str = Field("no_afb", description="the variant the others are divided by")
    seeds: Annotated[StrictInt, Field(gt=0)] | Annotated[list[Annotated[StrictInt, Field(ge=0)]],
                                                         Field(min_length=1)] | None = Field(
        None, description="a count, a positive integer (seeds 0..N-1), or a list of seeds; default the base "
        "scenario's seed")
    plant_perturbation: float = Field(0.0, ge=0, lt=1, description="each plant parameter (J, Fs, Fv, m1, m2, l1, l2) "
                                      "drawn uniformly within ± this fraction of nominal, from the point's seed")
    axes_seed: int = Field(0, ge=0, description="seed of the random axes' draws")
    axes: list[Axis] = Field(default_factory=list, description="[[axes]]: the swept keys")
    record: list[Annotated[int, Field(ge=0)]] = Field(
        default_factory=list, description="point ids to record as .rrd (every seed and variant of each)")

    @model_validator(mode="after")
    def _unique(self) -> "SweepFile":
        cols = [a.column for a in self.axes]
        if len(set(cols)) != len(cols):
            raise ValueError("axes: two axes with the same name")
        if isinstance(self.seeds, list) and len(set(self.seeds)) != len(self.seeds):
            raise ValueError(f"seeds: repeated seed in {self.seeds}")
        if self.variants is not None and len(set(self.variants)) != len(self.variants):
            raise ValueError(f"variants: repeated variant in {self.variants}")
        return self

    def seed_list(self, default: int) -> list[int]:
        if self.seeds is None:
            return [default]
        return list(range(self.seeds)) if isinstance(self.seeds, int) else list(self.seeds)


@dataclass
class Point:
    """One combination of axis values at one seed: its id, seed, axis values and drawn plant values."""

    point: int
    seed: int
    values: dict[str, object]                  # column → the axis value (lists as JSON text)
    plant: dict[str, float]                    # drawn plant values by column (empty without perturbation)
    overrides: dict[str, object] = field(repr=False)  # dotted scenario key → value, in the order applied


@dataclass
class Sweep:
    """A validated sweep: its file, the base scenario and the expanded points."""

    path: Path
    text: str
    spec: SweepFile
    base_path: Path
    base_text: str
    base: Scenario
    base_raw: dict
    variants: list[str]
    points: list[Point]
    columns: dict[str, str]  # axis column → "float64" | "int64" | "bool" | "string" (JSON text for lists)
    user_modules: dict[str, str] = field(default_factory=dict)  # resolved path → sha256 of users' controller code

    @property
    def sweep_sha256(self) -> str:
        return hashlib.sha256(self.text.encode()).hexdigest()

    @property
    def base_sha256(self) -> str:
        return hashlib.sha256(self.base_text.encode()).hexdigest()

    def scenario_table(self, point: Point) -> dict:
        """The TOML table ``point`` runs: the base file's with the point's overrides applied."""
        table = copy.deepcopy(self.base_raw)
        for k, v in point.overrides.items():
            _set(table, k, copy.deepcopy(v))
        return table

    def tasks(self) -> list[tuple[int, str, int]]:
        """Every (point, variant, seed) the sweep runs, in submission order."""
        return [(p.point, v, p.seed) for p in self.points for v in self.variants]


def _fail(path: Path, where: str, msg: str) -> UserError:
    return UserError(f"{path}: {where}: {msg}")


def _walk(node: object, parts: list[str]) -> tuple[bool, object]:
    """Follow ``parts`` through dicts and lists; (found, value)."""
    for p in parts:
        if isinstance(node, dict) and p in node:
            node = node[p]
        elif isinstance(node, list) and p.isdigit() and int(p) < len(node):
            node = node[int(p)]
        else:
            return False, None
    return True, node


def _check_key(path: Path, where: str, key: str, schema_view: dict, raw: dict) -> None:
    """A key must name a scenario field (list entries must exist in the base file)."""
    parts = key.split(".")
    if not key or any(not p for p in parts):
        raise _fail(path, where, f"not a dotted key, got {key!r}")
    if _walk(raw, parts)[0]:
        return  # set in the base file (under its own spelling, e.g. an alias such as events.N.at)
    node: object = schema_view
    for i, p in enumerate(parts):
        if isinstance(node, dict) and p in node:
            node = node[p]
        elif isinstance(node, list) and p.isdigit():
            if int(p) >= len(node):
                raise _fail(path, where, f"{'.'.join(parts[:i + 1])}: index {p} out of range "
                                         f"(the base scenario has {len(node)})")
            node = node[int(p)]
        elif node is None and i == len(parts) - 1:
            return  # an optional table the base file leaves unset (a variant's controller)
        else:
            at = ".".join(parts[:i + 1])
            raise _fail(path, where, f"{at}: no such key in the scenario schema, got {key!r}")
    found, _ = _walk(raw, parts[:-1])
    if not found and any(p.isdigit() for p in parts[:-1]):
        raise _fail(path, where, f"{key}: its list is not set in the base scenario")


def _set(raw: dict, key: str, value: object) -> None:
    node = raw
    parts = key.split(".")
    for p in parts[:-1]:
        if isinstance(node, list):
            node = node[int(p)]
        else:
            node = node.setdefault(p, {})
    if isinstance(node, list):
        node[int(parts[-1])] = value
    else:
        node[parts[-1]] = value


def _column_type(values: list[object]) -> str:
    if all(isinstance(v, bool) for v in values):
        return "bool"
    if all(isinstance(v, int) and not isinstance(v, bool) for v in values):
        return "int64"
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        return "float64"
    return "string"


def _perturb(nominal, seed: int, frac: float) -> dict[str, float]:  # noqa: ANN001 - PlantParams
    """Each plant parameter × (1 + frac·U(−1, 1)), drawn from ``seed`` in PERTURBED order."""
    rng = np.random.default_rng([_PERTURB_STREAM, seed])
    out: dict[str, float] = {}
    for p in PERTURBED:
        nom = np.atleast_1d(np.asarray(getattr(nominal, p), dtype=float))
        drawn = nom * (1.0 + frac * rng.uniform(-1.0, 1.0, nom.shape))
        if p in _PER_JOINT:
            out.update({f"plant.{p}.{j}": float(x) for j, x in zip(JOINTS, drawn)})
        else:
            out[f"plant.{p}"] = float(drawn[0])
    return out


def _plant_overrides(drawn: dict[str, float]) -> dict[str, object]:
    """Drawn values as ``[plant]`` keys (per-joint ones as 2-lists)."""
    out: dict[str, object] = {p: [drawn[f"plant.{p}.{j}"] for j in JOINTS] for p in _PER_JOINT}
    out.update({p: drawn[f"plant.{p}"] for p in PERTURBED[3:]})
    return out


def perturbed_plant(sc, seed: int, frac: float) -> dict[str, object]:  # noqa: ANN001 - a Scenario
    """``[plant]`` overrides with each parameter of ``sc``'s plant drawn within ± ``frac`` from ``seed`` (the
    sweep's ``plant_perturbation`` draw, for a run outside a sweep: ``pantilt-mj tune``)."""
    try:
        plant = read_params(load_model(sc.model_path(), sc.plant.overrides()))
    except UserError as exc:
        raise wrap(sc.path, exc) from None
    return _plant_overrides(_perturb(plant, seed, frac))


def _check_setters(path: Path, spec: SweepFile) -> None:
    """No key set twice: an axis on a key that ``seeds`` (simulation.seed), ``plant_perturbation`` (the
    drawn plant parameters) or another axis already sets, or on a table holding one of those, is an error."""
    set_by: dict[str, str] = {"simulation.seed": "seeds (every point runs every seed; list them there)"}
    if spec.plant_perturbation > 0 or any(PERTURBATION_AXIS in ax.keys for ax in spec.axes):
        set_by.update({f"plant.{p}": "plant_perturbation (drawn from the point's seed)" for p in PERTURBED})
    for i, ax in enumerate(spec.axes):
        for k in ax.keys:
            for other, who in set_by.items():
                if k == other or k.startswith(other + ".") or other.startswith(k + "."):
                    raise _fail(path, f"axes.{i}.key", f"{k!r} is already set by {who}")
        set_by.update({k: f"axes.{i}" for k in ax.keys})


def _check_columns(path: Path, spec: SweepFile) -> None:
    """No axis column named as one of the store's own columns (the drawn plant's ``plant.m2``, ``seed``, a
    metric…): a row would name that field twice, which the store cannot hold."""
    own = {*ROW_FIELDS, *perturbation_columns(), *(f"{ax}_{m}" for ax in JOINTS for m in METRICS)}
    for i, ax in enumerate(spec.axes):
        if ax.column in own:
            raise _fail(path, f"axes.{i}", f"its column {ax.column!r} is also one of the store's own columns "
                                           "(the drawn plant's, or a row field): give the axis a name, e.g. "
                                           f"name = {ax.column.rsplit('.', 1)[-1] + '_axis'!r}")


def _check_perturbation_axis(path: Path, i: int, ax: "Axis", spec: SweepFile) -> None:
    """An axis on ``plant_perturbation`` (the sweep's own fraction, not a scenario key): alone on its axis,
    every value a fraction in [0, 1), and the file's ``plant_perturbation`` left unset."""
    if len(ax.keys) != 1:
        raise _fail(path, f"axes.{i}.key", f"{PERTURBATION_AXIS!r} cannot be tied to other keys")
    if spec.plant_perturbation > 0:
        raise _fail(path, f"axes.{i}.key", f"{PERTURBATION_AXIS!r} is already set by the file's "
                                           f"plant_perturbation = {spec.plant_perturbation}: drop one")
    for v in ax.values if ax.values is not None else ax.range or []:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 <= v < 1:
            raise _fail(path, f"axes.{i}.values", f"{PERTURBATION_AXIS} is a fraction in [0, 1), got {v!r}")


def grid_size(spec: SweepFile, n_variants: int, n_seeds: int) -> int:
    """Runs of the sweep: points (the product of the axes' lengths) × seeds × variants."""
    n = n_seeds * n_variants
    for ax in spec.axes:
        n *= len(ax.values) if ax.values is not None else int(ax.count or 0)
    return n


def load_sweep(path: str | Path, yes: bool = False) -> Sweep:
    """Read a sweep file, validate it and its points' scenarios; raise UserError (one line) on any problem.

    Validation is linear in the axes: the point with every axis at its first value and, for each value
    of each axis, the point with that value and every other axis at its first are built and checked; a
    refusal that needs two axes' values together is a failed row. A grid above MAX_RUNS runs needs
    ``yes`` (``--yes``)."""
    path = Path(path)
    try:
        text = read_text(path, "sweep file")
        raw = tomllib.loads(text)
    except FileNotFoundError:
        raise UserError(f"{path}: sweep file not found") from None
    except UnicodeDecodeError as exc:
        raise UserError(f"{path}: cannot read: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise UserError(f"{path}: TOML syntax error: {exc}") from None
    try:
        spec = SweepFile(**raw)
    except ValidationError as exc:
        raise UserError(f"{path}: {_format(exc)}") from None

    base_path = (path.parent / spec.base).resolve()
    if not base_path.is_file():
        raise _fail(path, "base", f"cannot read the base scenario, got {spec.base!r}")
    table = read_table(base_path)  # with what it extends merged in; its text covers those files too
    base_raw, base_text = table.raw, table.text
    base = scenario_from_dict(copy.deepcopy(base_raw), base_path, base_text, table.origins)

    variants = spec.variants or list(base.variants)
    for v in variants:
        if v not in base.variants:
            raise _fail(path, "variants", f"{v!r} is not a variant of {spec.base} (has {', '.join(base.variants)})")
    if spec.baseline not in variants:
        raise _fail(path, "baseline", f"{spec.baseline!r} is not among the variants run ({', '.join(variants)})")

    schema_view = base.model_dump()
    for i, ax in enumerate(spec.axes):
        if PERTURBATION_AXIS in ax.keys:
            _check_perturbation_axis(path, i, ax, spec)
            continue
        for k in ax.keys:
            _check_key(path, f"axes.{i}.key", k, schema_view, base_raw)
    _check_setters(path, spec)
    _check_columns(path, spec)
    n_seeds = 1 if spec.seeds is None else spec.seeds if isinstance(spec.seeds, int) else len(spec.seeds)
    runs = grid_size(spec, len(variants), n_seeds)
    if runs > MAX_RUNS_EVER:
        raise _fail(path, "axes", f"the grid is {runs} runs (points × seeds × variants), above {MAX_RUNS_EVER}, "
                                  "more than one sweep's point list can hold: split it")
    if runs > MAX_RUNS and not yes:
        raise _fail(path, "axes", f"the grid is {runs} runs (points × seeds × variants), above {MAX_RUNS}: "
                                  "add --yes to run it")
    seeds = spec.seed_list(base.simulation.seed)
    rng = np.random.default_rng([_AXES_STREAM, spec.axes_seed])
    axis_values = [ax.draw(rng) for ax in spec.axes]
    columns = {ax.column: _column_type(vals) for ax, vals in zip(spec.axes, axis_values)}
    n_points = math.prod(len(v) for v in axis_values)
    for r in spec.record:
        if r >= n_points:
            raise _fail(path, "record", f"no point {r} (the sweep has {n_points}: 0..{n_points - 1})")

    # one point per value of each axis, every other axis at its first value (itertools.product order:
    # the last axis varies fastest, so axis i at value j, the others at 0, is point j · stride_i)
    strides = [math.prod(len(v) for v in axis_values[i + 1:]) for i in range(len(axis_values))]
    checked = sorted({0} | {j * strides[i] for i, vals in enumerate(axis_values) for j in range(len(vals))})
    points: list[Point] = []
    perturbing = spec.plant_perturbation > 0 or any(PERTURBATION_AXIS in ax.keys for ax in spec.axes)
    nominal_cache: dict[str, object] = {}
    for pid, combo in enumerate(itertools.product(*axis_values)):
        values, overrides = {}, {}
        for ax, val in zip(spec.axes, combo):
            for k in ax.keys:
                if k != PERTURBATION_AXIS:  # a sweep setting, not a scenario key
                    overrides[k] = val
            values[ax.column] = json.dumps(val) if columns[ax.column] == "string" else val
        frac = next((float(val) for ax, val in zip(spec.axes, combo) if PERTURBATION_AXIS in ax.keys),
                    spec.plant_perturbation)
        for s in seeds:
            extra: dict[str, object] = {"simulation.seed": s}
            drawn: dict[str, float] = {}
            if perturbing:  # every point draws (at 0 the nominal values), so every row has the plant columns
                drawn = _perturb(_nominal(path, nominal_cache, base_raw, base_path, base_text, pid, values,
                                          overrides), s, frac)
                extra.update({f"plant.{k}": v for k, v in _plant_overrides(drawn).items()})
            points.append(Point(pid, s, values, drawn, overrides | extra))
    sweep = Sweep(path, text, spec, base_path, base_text, base, base_raw, variants, points, columns)
    by_id = {p.point: p for p in reversed(points)}  # each point's first seed
    _check_builds(sweep, [by_id[pid] for pid in checked])
    return sweep


def _where(values: dict[str, object]) -> str:
    return ", ".join(f"{c}={v}" for c, v in values.items()) or "base"


def _point_scenario(sweep: Sweep, p: Point) -> Scenario:
    """The validated scenario of point ``p``; a one-line UserError naming the point."""
    try:
        return scenario_from_dict(sweep.scenario_table(p), sweep.base_path, sweep.base_text, sweep.base.origins)
    except ScenarioError as exc:
        msg = str(exc).removeprefix(f"{sweep.base_path}: ")
        raise _fail(sweep.path, f"point {p.point} ({_where(p.values)})", msg) from None


def _nominal(path: Path, cache: dict[str, object], base_raw: dict, base_path: Path, base_text: str, pid: int,
             values: dict[str, object], overrides: dict[str, object]) -> object:
    """The nominal plant parameters of a point (cached by the point's plant and model keys)."""
    plant = {k: v for k, v in overrides.items() if k.startswith("plant.")}
    key = json.dumps(plant, sort_keys=True, default=str)
    if key not in cache:
        table = copy.deepcopy(base_raw)
        for k, v in plant.items():
            _set(table, k, copy.deepcopy(v))
        try:
            sc = scenario_from_dict(table, base_path, base_text)
            cache[key] = read_params(load_model(sc.model_path(), sc.plant.overrides()))
        except UserError as exc:
            raise _fail(path, f"point {pid} ({_where(values)})",
                        str(exc).removeprefix(f"{base_path}: ")) from None
    return cache[key]


def _check_builds(sweep: Sweep, points: list[Point]) -> None:
    """Build (not run) every variant's loop at ``points`` — one point for each value of each axis — so a
    value refused beyond the schema (a control rate that does not divide the physics rate, a plant
    override the model cannot take) is a one-line error before anything runs, as `pantilt-mj validate`
    finds it. A refusal that needs two axes' values together is a failed row instead."""
    from ..runner import build_loop

    for p in points:
        sc = _point_scenario(sweep, p)
        for v in sweep.variants:
            try:  # a user's controller module is located and hashed, imported only when a worker runs the point
                loop = build_loop(sc, v, duration=2.0 / sc.simulation.control_rate, user_code=False)
                sweep.user_modules.update(getattr(loop.law, "sources", {}))  # what users' controllers load
            except UserError as exc:
                msg = str(exc).removeprefix(f"{sweep.base_path}: ")
                raise _fail(sweep.path, f"point {p.point} ({_where(p.values)}) [{v}]", msg) from None
