"""Rerun recordings of a run: the 3D pan-tilt, the paper's figures as time series, a blueprint.

This module is the only place that knows Rerun (rerun-sdk 0.41). It is a pure I/O
adapter: it reads a :class:`~pantilt_mj.sim.record.Record` (one row per control tick, SI
units) and writes an ``.rrd`` file; it computes nothing the controller or the metrics
need. See ``docs/recording.md`` for the entity paths and the blueprint.

What goes into a recording, per *root* (``run``, or one root per variant in a compare):

- one timeline, ``sim_time`` (a duration, seconds of simulated time);
- ``/<root>/world/...``: the MJCF's visual geoms as Rerun primitives under the body
  hierarchy (``/<root>/world/pan_link/tilt_link/arm``), each body with a
  ``Transform3D`` relative to its parent, computed with ``mj_kinematics`` from the
  recorded joint angles ``q`` at ``display_rate`` (default 50 Hz); a translucent
  ghost of the desired pose ``q_des`` under ``/<root>/world/ghost/...``; world axes;
- ``/<root>/series/<panel>/<joint>[/<line>]``: the time series, grouped like the
  paper's figures, angles in degrees (the ``_deg`` in the names);
- ``/<root>/events``: a text log of the run's events (and markers on the error plots).

Bulk data goes out with ``send_columns`` in chunks of ``chunk_seconds`` of simulated
time. The position error and the torque are logged at the record's full rate; the other
panels are decimated to ``series_rate`` (default 250 Hz, first row of each 1/rate bucket)
to keep a 60 s, 1 kHz recording well under 30 MB.

The file is written to a temporary name next to the final path and renamed only when the
recorder is closed, on every exit path (normal, exception, KeyboardInterrupt), so an
interrupted or diverged run still leaves a valid recording of what was logged and an
existing file is never half-overwritten.
"""

from __future__ import annotations

import atexit
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import uuid
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Any, Callable

import mujoco
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from .. import __version__
from ..errors import UserError
from .files import DEFAULT_CONNECT_TIMEOUT, room_problem
from ..sim.record import Record

__all__ = [
    "DEFAULT_DISPLAY_RATE",
    "DEFAULT_SERIES_RATE",
    "GraphicsUnavailable",
    "HeadlessViewer",
    "PANELS",
    "Recorder",
    "TIMELINE",
    "body_paths",
    "check_recording",
    "display_problem",
    "geom_archetypes",
    "make_blueprint",
    "screenshot",
    "series_path",
    "view",
    "write_recording",
]

APPLICATION_ID = "pantilt_mj"
TIMELINE = "sim_time"
DEFAULT_DISPLAY_RATE = 50.0  # Hz, body transforms of the 3D view
DEFAULT_SERIES_RATE = 250.0  # Hz, the decimated panels
DEFAULT_CHUNK_SECONDS = 2.0  # s of simulated time per send_columns chunk
# A floor under a recording's size, for the room check before writing: about half of what
# the paper run measures (600 kB of model, blueprint and static data, 215 kB per simulated
# second and root at the default rates).
MIN_STATIC_BYTES, MIN_BYTES_PER_SECOND = 300_000, 100_000


def viewer_problem(url: str, timeout: float) -> str:
    """Why nothing answers at the viewer ``url`` (rerun+http://HOST:PORT/...) within ``timeout`` s, or ``""``.

    A TCP connection is tried until it succeeds or the time is up: rerun's gRPC sink to a port where
    nothing listens waits for it without end (and without a word), so a command asks this first.
    """
    from urllib.parse import urlsplit

    parts = urlsplit(url)
    deadline = time.monotonic() + timeout
    while True:
        left = deadline - time.monotonic()
        try:
            with socket.create_connection((parts.hostname, parts.port), timeout=max(0.05, min(left, 1.0))):
                return ""
        except OSError as exc:
            if time.monotonic() + 0.1 >= deadline:
                return f"did not answer at {url} within {timeout:g} s ({exc.strerror or exc})"
            time.sleep(0.1)


# A recording's size: static data, then per simulated second and root a fixed part and a part per Hz of
# each kind of panel: the full-rate panels (error, torque), the decimated panels, the 3D view's transforms
# (fitted to 20 s runs of the paper scenario at the default rates, rate_hz 100 and 20: docs/long-runs.md).
STATIC_BYTES, BYTES_PER_SECOND = 560_000, 15_500
BYTES_PER_HZ_FULL, BYTES_PER_HZ_SERIES, BYTES_PER_HZ_DISPLAY = 124.0, 262.0, 640.0


def recording_bytes(roots: int, duration: float, control_rate: float, rate_hz: float | None) -> int:
    """The expected size of a recording of ``roots`` runs of ``duration`` s at the default panel rates,
    capped at ``rate_hz`` (None: the control rate) [bytes]."""
    cap = control_rate if rate_hz is None else min(rate_hz, control_rate)
    per_s = (BYTES_PER_SECOND + BYTES_PER_HZ_FULL * cap + BYTES_PER_HZ_SERIES * min(DEFAULT_SERIES_RATE, cap)
             + BYTES_PER_HZ_DISPLAY * min(DEFAULT_DISPLAY_RATE, cap))
    return int(STATIC_BYTES + roots * duration * per_s)


def min_recording_bytes(roots: int, duration: float | None) -> int:
    """A lower bound on the size of a recording of ``roots`` runs of ``duration`` s each [bytes]."""
    return int(MIN_STATIC_BYTES + roots * MIN_BYTES_PER_SECOND * (duration or 0.0))


LIVE_FLUSH_INTERVAL = 0.25  # s of wall time between flushes while a viewer is attached
DEG = 180.0 / np.pi

Event = tuple[float, float | None, str]


class GraphicsUnavailable(UserError):
    """The headless Rerun viewer found no graphics adapter (no GPU, no software Vulkan)."""


# --------------------------------------------------------------------------------------
# The panels: what is logged, under which name, at which rate.
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Line:
    """One line of a panel: ``leaf`` ('' = the panel entity itself) and its values.

    ``values(fields, true_params)`` returns shape (k, n) from the record's fields
    sliced to the rows being logged (SI units), already converted to the panel's unit.
    """

    leaf: str
    label: str
    values: Callable[[Mapping[str, np.ndarray], Mapping[str, np.ndarray]], np.ndarray | None]
    reference: bool = False  # a constant reference line (true value), logged sparsely


@dataclass(frozen=True)
class Panel:
    """A figure panel: entity ``/<root>/series/<key>/<joint>``, one view per joint."""

    key: str
    title: str
    tab: str
    lines: tuple[Line, ...]
    full_rate: bool = False


def _f(name: str, scale: float = 1.0) -> Callable[..., np.ndarray]:
    return lambda fields, _true: fields[name] * scale


def _true(name: str) -> Callable[..., np.ndarray | None]:
    def values(fields: Mapping[str, np.ndarray], true: Mapping[str, np.ndarray]) -> np.ndarray | None:
        if name not in true:
            return None
        k = len(fields["t"])
        return np.broadcast_to(np.asarray(true[name], dtype=float), (k, fields["q"].shape[1]))

    return values


TAB_PAPER = "Figs 3-9 (tracking)"
TAB_ESTIMATES = "Figs 10-13 (estimates)"
TAB_OBSERVER = "Observer & encoder"
TAB_INTERNALS = "Internals"

PANELS: tuple[Panel, ...] = (
    Panel("q_des_deg", "Fig 3: desired q_d [deg]", TAB_PAPER, (Line("", "q_d", _f("q_des", DEG)),)),
    Panel(
        "error_deg",
        "Figs 4-5: error q_d − q [deg]",
        TAB_PAPER,
        (Line("", "e", lambda f, _t: (f["q_des"] - f["q"]) * DEG),),
        full_rate=True,
    ),
    Panel("tau_Nm", "Figs 6-7: torque τ [N·m]", TAB_PAPER, (Line("", "τ", _f("tau")),), full_rate=True),
    Panel(
        "theta_hat_Nm",
        "Figs 8-9: learning feedforward ϑ̂ [N·m]",
        TAB_PAPER,
        (Line("", "ϑ̂", _f("theta_hat")),),
    ),
    Panel(
        "Fs_Nm",
        "Figs 10-11: static friction F̂s [N·m]",
        TAB_ESTIMATES,
        (Line("estimate", "F̂s", _f("Fs_hat")), Line("true", "Fs true", _true("Fs"), reference=True)),
    ),
    Panel(
        "J_kgm2",
        "Figs 12-13: motor inertia Ĵ [kg·m²]",
        TAB_ESTIMATES,
        (Line("estimate", "Ĵ", _f("J_hat")), Line("true", "J true", _true("J"), reference=True)),
    ),
    Panel(
        "velocity_deg_s",
        "velocity: observer vs truth [deg/s]",
        TAB_OBSERVER,
        (Line("estimate", "q̂̇", _f("qd_hat", DEG)), Line("truth", "q̇", _f("qd", DEG))),
    ),
    Panel(
        "acceleration_deg_s2",
        "acceleration: observer vs truth [deg/s²]",
        TAB_OBSERVER,
        (Line("estimate", "q̂̈", _f("qdd_hat", DEG)), Line("truth", "q̈", _f("qdd", DEG))),
    ),
    Panel(
        "angle_deg",
        "angle: encoder vs truth [deg]",
        TAB_OBSERVER,
        (Line("encoder", "y", _f("y", DEG)), Line("truth", "q", _f("q", DEG))),
    ),
    Panel("r_h_deg_s", "filtered error r_h, eq (14) [deg/s]", TAB_INTERNALS, (Line("", "r_h", _f("r_h", DEG)),)),
    Panel("tau_dist_Nm", "disturbance torque [N·m]", TAB_INTERNALS, (Line("", "τ_dist", _f("tau_dist")),)),
)
TABS = (TAB_PAPER, TAB_ESTIMATES, TAB_OBSERVER, TAB_INTERNALS)

# Line colours: one hue per root (compare: root 0 blue, root 1 orange, ...); the second
# line of a panel (truth / reference) in a lighter shade of it.
_ROOT_COLORS = np.array(
    [[31, 119, 180], [255, 127, 14], [44, 160, 44], [214, 39, 40], [148, 103, 189], [140, 86, 75]], dtype=float
)
_GHOST_RGBA = (90, 220, 120, 70)  # translucent green
_GHOST_INFLATE = 0.03  # the ghost is drawn 3 % larger: no z-fighting when tracking is good


def _color(root_index: int, line_index: int) -> list[int]:
    base = _ROOT_COLORS[root_index % len(_ROOT_COLORS)]
    if line_index > 0:
        base = base + (255.0 - base) * 0.55
    return [int(round(c)) for c in base] + [255]


def series_path(root: str, panel: str, joint: str, leaf: str = "") -> str:
    """Entity path of one series, e.g. ``/run/series/error_deg/pan``."""
    path = f"/{root}/series/{panel}/{joint}"
    return f"{path}/{leaf}" if leaf else path


# --------------------------------------------------------------------------------------
# The 3D adapter: MJCF visual geoms -> Rerun primitives, body poses -> Transform3D.
# --------------------------------------------------------------------------------------


def _quat_xyzw(q_wxyz: np.ndarray) -> np.ndarray:
    q = np.asarray(q_wxyz, dtype=float)
    return np.concatenate([q[..., 1:4], q[..., :1]], axis=-1)


def _quat_conj(q: np.ndarray) -> np.ndarray:
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of wxyz quaternions, broadcasting over leading axes."""
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def _quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors ``v`` (..., 3) by wxyz quaternions ``q`` (..., 4)."""
    qv = np.concatenate([np.zeros(v.shape[:-1] + (1,)), v], axis=-1)
    return _quat_mul(_quat_mul(q, qv), _quat_conj(q))[..., 1:]


def _entity_part(name: str) -> str:
    return rr.escape_entity_path_part(name)


def body_paths(model: mujoco.MjModel) -> list[str]:
    """Entity path of every body below ``world``, by body id (``''`` for the world body).

    E.g. ``['', 'pan_link', 'pan_link/tilt_link']`` for the pan-tilt.
    """
    paths = [""]
    for b in range(1, model.nbody):
        name = _entity_part(model.body(b).name or f"body{b}")
        parent = paths[model.body_parentid[b]]
        paths.append(f"{parent}/{name}" if parent else name)
    return paths


def _geom_rgba(model: mujoco.MjModel, g: int) -> np.ndarray:
    rgba = np.array(model.geom_rgba[g], dtype=float)
    mat = model.geom_matid[g]
    if mat >= 0 and np.allclose(rgba, [0.5, 0.5, 0.5, 1.0]):  # MuJoCo: material colour unless rgba set
        rgba = np.array(model.mat_rgba[mat], dtype=float)
    return rgba


def geom_archetypes(
    model: mujoco.MjModel, rgba: Sequence[int] | None = None, inflate: float = 0.0
) -> list[tuple[int, str, list[Any]]]:
    """Rerun archetypes for the visual geoms of ``model``.

    Returns ``(body_id, geom_entity_name, [archetype, ...])`` per drawn geom, posed in
    its body's frame (MuJoCo's compiled ``geom_pos``/``geom_quat``). Box, cylinder,
    capsule, sphere, ellipsoid and mesh are drawn; a plane as a thin box; height fields
    and SDFs are skipped. Geoms in group 3 or above (MuJoCo's hidden groups) and fully
    transparent ones are skipped. ``rgba`` (0-255) overrides every colour and
    ``inflate`` (a fraction) enlarges every geom about its centre: the ghost, drawn
    slightly larger so that it does not z-fight with the body it coincides with.
    """
    out: list[tuple[int, str, list[Any]]] = []
    G = mujoco.mjtGeom
    solid = rr.components.FillMode.Solid
    for g in range(model.ngeom):
        color = np.asarray(rgba, dtype=float) / 255.0 if rgba is not None else _geom_rgba(model, g)
        if model.geom_group[g] >= 3 or color[3] <= 0.0:
            continue
        colors = [int(round(c * 255)) for c in color]
        kind = mujoco.mjtGeom(int(model.geom_type[g]))  # an enum: `in` on numpy ints is unreliable
        size = np.array(model.geom_size[g], dtype=float) * (1.0 + inflate)
        pos = np.array(model.geom_pos[g], dtype=float)
        quat = np.array(model.geom_quat[g], dtype=float)
        xyzw = _quat_xyzw(quat)
        name = _entity_part(model.geom(g).name or f"geom{g}")
        arch: list[Any]
        if kind == G.mjGEOM_BOX:
            arch = [rr.Boxes3D(half_sizes=[size], centers=[pos], quaternions=[xyzw], colors=[colors], fill_mode=solid)]
        elif kind == G.mjGEOM_PLANE:
            half = [size[0] or 1.0, size[1] or 1.0, 1e-4]
            arch = [rr.Boxes3D(half_sizes=[half], centers=[pos], quaternions=[xyzw], colors=[colors], fill_mode=solid)]
        elif kind == G.mjGEOM_CYLINDER:
            arch = [
                rr.Cylinders3D(
                    lengths=[2 * size[1]], radii=[size[0]], centers=[pos], quaternions=[xyzw], colors=[colors],
                    fill_mode=solid,
                )
            ]
        elif kind == G.mjGEOM_CAPSULE:
            # MuJoCo: centred on pos along local z; Rerun: starts at the translation along +z.
            start = pos + _quat_rotate(quat, np.array([0.0, 0.0, -size[1]]))
            arch = [
                rr.Capsules3D(
                    lengths=[2 * size[1]], radii=[size[0]], translations=[start], quaternions=[xyzw],
                    colors=[colors], fill_mode=solid,
                )
            ]
        elif kind in (G.mjGEOM_SPHERE, G.mjGEOM_ELLIPSOID):
            half = [size[0]] * 3 if kind == G.mjGEOM_SPHERE else size
            arch = [rr.Ellipsoids3D(half_sizes=[half], centers=[pos], quaternions=[xyzw], colors=[colors], fill_mode=solid)]
        elif kind == G.mjGEOM_MESH and model.geom_dataid[g] >= 0:
            m = model.geom_dataid[g]
            v0, nv = model.mesh_vertadr[m], model.mesh_vertnum[m]
            f0, nf = model.mesh_faceadr[m], model.mesh_facenum[m]
            arch = [
                rr.Mesh3D(
                    vertex_positions=model.mesh_vert[v0 : v0 + nv] * (1.0 + inflate),
                    triangle_indices=model.mesh_face[f0 : f0 + nf],
                    albedo_factor=colors,
                ),
                rr.InstancePoses3D(translations=[pos], quaternions=[xyzw]),
            ]
        else:
            continue
        out.append((int(model.geom_bodyid[g]), name, arch))
    return out


def model_joints(model: mujoco.MjModel) -> tuple[list[int], list[str]]:
    """Ids and names of the model's 1-dof (hinge, slide) joints: the record's columns, in order.

    A compliant drive's rotor hinge (``<joint>_motor``, pantilt_mj.plant.model) is not a record column: the
    record holds the link angles, and the rotor body has nothing to draw.
    """
    from ..plant.model import MOTOR_SUFFIX

    kinds = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
    names = [model.joint(j).name for j in range(model.njnt)]
    ids = [j for j in range(model.njnt) if int(model.jnt_type[j]) in kinds
           and not (names[j].endswith(MOTOR_SUFFIX) and names[j][: -len(MOTOR_SUFFIX)] in names)]
    return ids, [_entity_part(model.joint(j).name or f"joint{j}") for j in ids]


class _Kinematics:
    """Body poses relative to their parents, from joint angles, on a private MjData."""

    def __init__(self, model: mujoco.MjModel) -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        ids, self.joint_names = model_joints(model)
        self.qposadr = np.array([model.jnt_qposadr[j] for j in ids], dtype=int)
        self.parent = np.array(model.body_parentid)

    def relative_poses(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Translations (k, nbody, 3) [m] and wxyz quaternions (k, nbody, 4) of each body in its parent frame."""
        m, d = self.model, self.data
        k = len(q)
        xpos = np.empty((k, m.nbody, 3))
        xquat = np.empty((k, m.nbody, 4))
        for i in range(k):
            d.qpos[self.qposadr] = q[i]
            mujoco.mj_kinematics(m, d)
            xpos[i] = d.xpos
            xquat[i] = d.xquat
        pq = xquat[:, self.parent]
        inv = _quat_conj(pq)
        t_rel = _quat_rotate(inv, xpos - xpos[:, self.parent])
        q_rel = _quat_mul(inv, xquat)
        return t_rel, q_rel


# --------------------------------------------------------------------------------------
# Blueprint
# --------------------------------------------------------------------------------------


def _eye(model: mujoco.MjModel | None) -> rrb.EyeControls3D | None:
    """A camera looking at the model's centre from the front right, above (from ``model.stat``)."""
    if model is None:
        return None
    c = np.array(model.stat.center, dtype=float)
    r = float(model.stat.extent) or 1.0
    # 1.5 extents away: the whole arm (its tip sweeps a sphere of about one extent) stays in the frame
    direction = np.array([0.55, -0.85, 0.5]) / np.linalg.norm([0.55, -0.85, 0.5])
    return rrb.EyeControls3D(position=c + 1.5 * r * direction, look_target=c, eye_up=[0.0, 0.0, 1.0])


def _time_axis(duration: float | None) -> rrb.TimeAxis:
    """The plots' time axis: the whole run, [0, duration] s (the viewer's default is a window
    around the time cursor, which hides the start of a run). "Independent": a linked axis
    would take the viewer's shared range instead of this one."""
    B = rr.encodings.TimeRangeBoundary
    end = B.infinite() if duration is None else B.absolute(seconds=float(duration))
    return rrb.TimeAxis(link="Independent", view_range=rr.encodings.TimeRange(start=B.absolute(seconds=0.0), end=end))


def make_blueprint(roots: Sequence[str], joints: Sequence[str], model: mujoco.MjModel | None = None,
                   duration: float | None = None) -> rrb.Blueprint:
    """The default layout: 3D views and events on the left, the figure panels in tabs.

    Every figure view overlays all roots (compare: AFB and no-AFB on the same error and
    torque plots); one view per joint, pan in the left column, tilt in the right. The
    plots show the whole run, [0, ``duration``] s. With several roots the legend (one
    colour per root) is drawn only on the desired-trajectory plots, the same for every
    root, so that no legend hides a trace that differs; a second line of a panel (truth,
    true value) is a lighter shade of its root's colour, as the view's title says.
    """
    multi = len(roots) > 1
    tabs = []
    for tab in TABS:
        views = []
        for panel in (p for p in PANELS if p.tab == tab):
            title = panel.title
            if multi and len(panel.lines) > 1:
                title += f" · lighter: {panel.lines[1].leaf}"
            for joint in joints:
                legend = rrb.PlotLegend(corner="LeftTop", visible=not multi or panel.key == "q_des_deg")
                views.append(
                    rrb.TimeSeriesView(
                        name=f"{joint} · {title}",
                        origin="/",
                        contents=[f"{series_path(r, panel.key, joint)}/**" for r in roots],
                        axis_x=_time_axis(duration),
                        plot_legend=legend,
                    )
                )
        tabs.append(rrb.Grid(*views, grid_columns=len(joints), name=tab))
    left = [
        rrb.Spatial3DView(
            name=f"3D · {r} (ghost: desired)", origin=f"/{r}/world", contents="$origin/**", eye_controls=_eye(model)
        )
        for r in roots
    ]
    left.append(rrb.TextLogView(name="events", origin="/", contents=[f"/{r}/events/**" for r in roots]))
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(*left, row_shares=[3] * len(roots) + [1]),
            rrb.Tabs(*tabs, active_tab=0),
            column_shares=[1, 2],
        ),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed", timeline=TIMELINE),
    )


# --------------------------------------------------------------------------------------
# Properties
# --------------------------------------------------------------------------------------


def _git_commit() -> str | None:
    """``git rev-parse HEAD`` of the repository holding this package (+ ``-dirty``), or None."""
    repo = Path(__file__).resolve().parents[2]
    try:
        head = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=repo, capture_output=True, text=True, timeout=5, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"], cwd=repo, capture_output=True, text=True,
            timeout=5,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return f"{head}-dirty" if dirty else head or None


def _flatten(d: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested dict -> ``{'a.b.c': value}`` with values Rerun can store (str, numbers, arrays)."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}.{k}" if prefix else str(k)
        if isinstance(v, Mapping):
            out.update(_flatten(v, key))
        elif v is None:
            continue
        elif isinstance(v, (str, bool, int, float, np.number, np.bool_)):
            out[key] = v.item() if isinstance(v, (np.number, np.bool_)) else v
        elif isinstance(v, Path):
            out[key] = str(v)
        else:
            arr = np.asarray(v)
            if arr.dtype.kind in "biuf":
                out[key] = arr.astype(float).ravel()
            else:
                out[key] = [str(x) for x in np.atleast_1d(arr).ravel()]
    return out


def _any_values(values: Mapping[str, Any]) -> rr.AnyValues:
    return rr.AnyValues(**{k: (v if isinstance(v, (list, np.ndarray)) else [v]) for k, v in values.items()})


# --------------------------------------------------------------------------------------
# Paths
# --------------------------------------------------------------------------------------


def _prepare_path(path: str | Path, force: bool) -> tuple[Path, Path]:
    """Check the output path and create the temporary file next to it.

    Returns ``(final, temporary)``. Raises :class:`UserError` (one line) for an existing
    file without ``force``, a path that is a directory, or a directory that cannot be
    created or written.
    """
    final = Path(path)
    if final.suffix != ".rrd":
        raise UserError(f"{final}: a recording must end in .rrd")
    if final.is_dir():
        raise UserError(f"{final}: is a directory")
    if final.exists() and not force:
        raise UserError(f"{final}: exists (use --force to overwrite)")
    parent = final.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=parent, prefix=f".{final.name}.", suffix=".partial")
        os.close(fd)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp's 0600 would survive the rename
    except OSError as exc:
        raise UserError(f"{final}: cannot write to {parent}: {exc.strerror or exc}") from None
    return final, Path(tmp)


def _rerun_executable() -> str:
    """The ``rerun`` executable that rerun-sdk installs (next to this Python first)."""
    sibling = Path(sys.executable).parent / "rerun"
    if sibling.is_file() and os.access(sibling, os.X_OK):
        return str(sibling)
    found = shutil.which("rerun")
    if found is None:
        raise UserError("rerun: viewer executable not found (it comes with rerun-sdk)")
    return found


# --------------------------------------------------------------------------------------
# The recorder
# --------------------------------------------------------------------------------------


@dataclass
class _RootState:
    """Per-root logging state: the pending rows and the decimation buckets."""

    index: int
    pending: list[Record] = field(default_factory=list)  # owned copies of the rows not yet sent
    series_bucket: float = -np.inf
    full_bucket: float = -np.inf
    display_bucket: float = -np.inf
    rows_logged: int = 0
    last_t: float | None = None


def _time_column(t: np.ndarray) -> list[rr.TimeColumn]:
    """The ``sim_time`` index of seconds ``t``, rounded (not truncated) to nanoseconds."""
    return [rr.TimeColumn(TIMELINE, duration=np.round(np.asarray(t, dtype=float) * 1e9).astype("timedelta64[ns]"))]


def _decimate(t: np.ndarray, rate: float | None, last_bucket: float) -> tuple[np.ndarray, float]:
    """Mask of the first row of each ``1/rate`` time bucket, continuing across chunks."""
    if rate is None or len(t) == 0:
        return np.ones(len(t), dtype=bool), last_bucket
    b = np.floor(t * rate + 1e-6)
    prev = np.concatenate([[last_bucket], b[:-1]])
    return b > prev, float(max(last_bucket, b[-1]))


class Recorder:
    """Write one or more runs' records to an ``.rrd`` file, in chunks, possibly live.

    Parameters
    ----------
    path:
        Final ``.rrd`` path. Written under a temporary name next to it and renamed by
        :meth:`finish` / :meth:`close` (also on exceptions and KeyboardInterrupt).
    model:
        The compiled MjModel of the run (geoms, bodies, joints for the 3D view).
    roots:
        Entity roots, one per record: ``["run"]``, or e.g. ``["afb", "no_afb"]`` for a
        compare. All share the ``sim_time`` timeline.
    meta:
        Recording properties: ``scenario`` (name), ``scenario_file`` (path),
        ``scenario_text`` (the file's text), ``variant``, ``seed``, and any further
        scalar/string entries. The package version and git commit are added.
    true_params:
        True plant values for the reference lines: ``"J"`` [kg·m²] and ``"Fs"`` [N·m],
        each shape (n,). Missing keys draw no reference line.
    display_rate:
        Rate [Hz] of the 3D body transforms (≥ 30 Hz recommended; default 50 Hz).
    series_rate:
        Rate [Hz] of the decimated panels (all but error and torque, which are logged
        at the record's rate); ``None`` logs every panel at full rate.
    rate_hz:
        The highest rate [Hz] of anything logged (a scenario's ``recording.rate_hz``): error and
        torque are decimated to it, ``series_rate`` and ``display_rate`` capped at it (None: the
        record's rate, as the paper's recording).
    spawn:
        Also spawn a Rerun viewer and stream to it (never by default: headless).
    connect:
        Also stream to a running viewer at this gRPC URL, e.g.
        ``rerun+http://127.0.0.1:9876/proxy``.
    force:
        Overwrite an existing file at ``path`` (when the recorder closes).
    target:
        The final path when the caller stages the file: ``path`` is then written as is
        and left for the caller to rename (:class:`pantilt_mj.output.files.Outputs`); errors
        name ``target``; ``force`` is ignored.
    chunk_seconds:
        Simulated seconds buffered per ``send_columns`` chunk (bigger: smaller file).
    duration:
        The run's planned length [s]: the plots' time axis spans [0, duration] (None: the
        data's extent as the viewer chooses it).
    """

    def __init__(
        self,
        path: str | Path,
        model: mujoco.MjModel,
        *,
        roots: Sequence[str] = ("run",),
        meta: Mapping[str, Any] | None = None,
        true_params: Mapping[str, np.ndarray] | None = None,
        display_rate: float = DEFAULT_DISPLAY_RATE,
        series_rate: float | None = DEFAULT_SERIES_RATE,
        spawn: bool = False,
        connect: str | None = None,
        force: bool = False,
        chunk_seconds: float = DEFAULT_CHUNK_SECONDS,
        target: str | Path | None = None,
        duration: float | None = None,
        rate_hz: float | None = None,
        connect_timeout: float = DEFAULT_CONNECT_TIMEOUT,
    ) -> None:
        roots = list(roots)
        if not roots or len(set(roots)) != len(roots):
            raise ValueError(f"roots: need distinct names, got {roots!r}")
        for r in roots:
            if not r or "/" in r or r != _entity_part(r):
                raise ValueError(f"root {r!r}: must be a plain entity name (letters, digits, _ or -)")
        if not display_rate > 0 or (series_rate is not None and not series_rate > 0):
            raise ValueError("display_rate and series_rate must be positive")
        self.model = model
        self.roots = roots
        self.rate_hz = None if rate_hz is None else float(rate_hz)
        cap = self.rate_hz if self.rate_hz is not None else np.inf
        self.display_rate = float(min(display_rate, cap))
        self.series_rate = None if series_rate is None and rate_hz is None else float(min(series_rate or cap, cap))
        self.chunk_seconds = float(chunk_seconds)
        self.true_params = {k: np.asarray(v, dtype=float) for k, v in (true_params or {}).items()}
        self._kin = _Kinematics(model)
        self._joints = self._kin.joint_names
        self._paths = body_paths(model)
        self._state = {r: _RootState(i) for i, r in enumerate(roots)}
        self._closed = False
        self._live = bool(spawn or connect)
        self._last_flush_wall = time.monotonic()
        self._direct = target is not None
        self._target = Path(target) if target is not None else Path(path)
        self.path, self._tmp = (Path(path), Path(path)) if self._direct else _prepare_path(path, force)
        # rerun-sdk's file sink can hang in set_sinks when its first write fails, so a file size
        # limit or a disk that cannot hold even a short recording is refused here, in one line
        room = room_problem(self._tmp.parent, min_recording_bytes(len(roots), duration))
        if room:
            self._abandon()
            raise UserError(f"{self._target}: cannot write the recording ({room}); nothing was replaced")
        try:
            self._rec = rr.RecordingStream(APPLICATION_ID, recording_id=uuid.uuid4())
            sinks: list[Any] = [rr.FileSink(str(self._tmp))]
            urls: list[str] = []
            if spawn:
                port = 9876
                rr.spawn(port=port, connect=False, executable_path=_rerun_executable(), recording=self._rec)
                urls.append(f"rerun+http://127.0.0.1:{port}/proxy")
                problem = viewer_problem(urls[-1], connect_timeout)
                if problem:  # a sink to a viewer that never came up would wait for it
                    raise UserError(f"--live: the spawned viewer {problem}")
            if connect and connect not in urls:
                urls.append(connect)
            sinks += [rr.GrpcSink(u) for u in urls]
            self._rec.set_sinks(*sinks, default_blueprint=make_blueprint(roots, self._joints, model, duration))
            self._send_meta(dict(meta or {}))
            for r in roots:
                self._send_static(r)
        except BaseException:
            self._abandon()
            raise
        atexit.register(self._atexit)

    @property
    def recording_id(self) -> str:
        """The Rerun recording id (a UUID) of this recording."""
        return self._rec.get_recording_id()

    # -- context manager -------------------------------------------------------------

    def __enter__(self) -> Recorder:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if exc_type is None:
            self.finish(None)
        else:
            status = "interrupted" if issubclass(exc_type, KeyboardInterrupt) else f"failed: {exc_type.__name__}: {exc}"
            self.close(status=status)

    # -- public API --------------------------------------------------------------------

    def log_chunk(self, root: str, record: Record, start: int, stop: int) -> None:
        """Log rows ``start:stop`` of ``record`` under ``/<root>``.

        Rows are buffered and sent in chunks of ``chunk_seconds`` of simulated time
        (and at least every 0.25 s of wall time while a viewer is attached). Rows kept for a
        later chunk are copied, so the caller may reuse its record (a run's window) after the call.
        Calls pass consecutive rows of a run.
        """
        self._check_open()
        st = self._root(root)
        if not 0 <= start <= stop <= record.size:
            raise ValueError(f"rows {start}:{stop} outside the record's {record.size} filled rows")
        if start == stop:
            return
        if record.n != len(self._joints):
            raise ValueError(f"record has {record.n} joints, the model {len(self._joints)} ({', '.join(self._joints)})")
        first = st.pending[0].data[0, 0] if st.pending else record.data[start, 0]
        span = record.data[stop - 1, 0] - first
        now = time.monotonic()
        if span >= self.chunk_seconds or (self._live and now - self._last_flush_wall >= LIVE_FLUSH_INTERVAL):
            self._flush(root, (record, start, stop))
        else:
            st.pending.append(record.rows(start, stop))

    def log_events(self, root: str, events: Iterable[Event]) -> None:
        """Log events ``(t_start [s], t_end [s] or None, label)`` under ``/<root>/events``.

        Each becomes a text-log entry at ``t_start`` (and one at ``t_end``) and a marker
        at 0 on the root's error plots.
        """
        self._check_open()
        self._root(root)
        times: list[float] = []
        texts: list[str] = []
        for t0, t1, label in events:
            times.append(float(t0))
            texts.append(f"{label}" if t1 is None else f"{label} (start, until {float(t1):g} s)")
            if t1 is not None:
                times.append(float(t1))
                texts.append(f"{label} (end)")
        if not times:
            return
        order = np.argsort(times, kind="stable")
        t = np.asarray(times)[order]
        idx = _time_column(t)
        self._rec.send_columns(
            f"/{root}/events", indexes=idx, columns=rr.TextLog.columns(text=[texts[i] for i in order])
        )
        for joint in self._joints:
            self._rec.send_columns(
                series_path(root, "error_deg", joint, "events"),
                indexes=idx,
                columns=rr.Scalars.columns(scalars=np.zeros(len(t))),
            )

    def finish(self, metrics: Mapping[str, Any] | None = None) -> Path:
        """Log ``metrics`` as a recording property, finalise and rename the file; return its path."""
        if self._closed:
            return self.path
        if metrics:
            try:
                self._rec.send_property("metrics", _any_values(_flatten(metrics)))
            except BaseException:
                self.close(status="failed while logging metrics")
                raise
        self.close(status="complete")
        return self.path

    def close(self, status: str = "closed") -> None:
        """Send what is pending, finalise the file and rename it to the final path.

        Safe to call more than once and on any exit path; ``status`` is stored as the
        ``status`` recording property (``complete``, ``interrupted``, ``failed: ...``).
        """
        if self._closed:
            return
        self._closed = True
        atexit.unregister(self._atexit)
        try:
            for r in self.roots:
                try:
                    self._flush(r)
                except Exception:  # noqa: BLE001 - keep what was logged; the file must still close
                    status = f"{status}; last rows not logged"
            self._rec.send_property("status", _any_values({"status": status}))
        finally:
            try:
                self._rec.flush()
            except RuntimeError as exc:  # the file writer stopped: a full disk or a file size limit
                self._rec.disconnect()
                if not self._direct:
                    self._tmp.unlink(missing_ok=True)
                raise UserError(f"{self._target}: cannot write the recording ({exc}: disk full or file size "
                                "limit?); nothing was replaced") from None
            self._rec.disconnect()
            try:  # rerun's file writer can stop at a full disk or a size limit without saying so
                _timelines(self._tmp)  # whole, even if a run interrupted at its start logged no data
            except UserError as exc:
                if not self._direct:
                    self._tmp.unlink(missing_ok=True)
                raise UserError(f"{self._target}: cannot write the recording (the file came out incomplete: "
                                f"disk full or file size limit?); nothing was replaced") from exc
            if not self._direct:
                os.replace(self._tmp, self.path)

    # -- internals ---------------------------------------------------------------------

    def _atexit(self) -> None:
        try:
            self.close(status="interrupted (process exit)")
        except Exception:  # noqa: BLE001 - best effort at interpreter exit
            pass

    def _abandon(self) -> None:
        """Construction failed: drop the temporary file, leave the final path untouched."""
        self._closed = True
        try:
            rec = getattr(self, "_rec", None)
            if rec is not None:
                rec.disconnect()
        finally:
            if not self._direct:
                self._tmp.unlink(missing_ok=True)

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError(f"{self.path}: recorder already closed")

    def _root(self, root: str) -> _RootState:
        try:
            return self._state[root]
        except KeyError:
            raise ValueError(f"root {root!r}: not one of {self.roots}") from None

    def _send_meta(self, meta: dict[str, Any]) -> None:
        scenario = meta.get("scenario") or "run"
        variant = meta.get("variant")
        self._rec.send_recording_name(f"{scenario} ({variant})" if variant else str(scenario))
        props = {k: v for k, v in meta.items() if k != "scenario_text"}
        props.update(
            package_version=__version__,
            git_commit=_git_commit() or "unknown",
            roots=",".join(self.roots),
            display_rate_hz=self.display_rate,
            series_rate_hz=self.series_rate if self.series_rate is not None else 0.0,
        )
        self._rec.send_property("run", _any_values(_flatten(props)))
        if meta.get("scenario_text") is not None:
            self._rec.send_property(
                "scenario_file",
                _any_values({"path": str(meta.get("scenario_file", "")), "text": str(meta["scenario_text"])}),
            )

    def _send_static(self, root: str) -> None:
        """Geometry, ghost, axes and series styling of one root (static)."""
        rec, st = self._rec, self._state[root]
        world = f"/{root}/world"
        rec.log(world, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        rec.log(f"{world}/axes", rr.TransformAxes3D(0.5), static=True)
        paths = self._paths
        for body, name, archetypes in geom_archetypes(self.model):
            base = f"{world}/{paths[body]}" if paths[body] else world
            for a in archetypes:
                rec.log(f"{base}/{name}", a, static=True)
        for body, name, archetypes in geom_archetypes(self.model, rgba=_GHOST_RGBA, inflate=_GHOST_INFLATE):
            if body == 0:
                continue
            for a in archetypes:
                rec.log(f"{world}/ghost/{paths[body]}/{name}", a, static=True)
        multi = len(self.roots) > 1
        for panel in PANELS:
            for joint in self._joints:
                for li, line in enumerate(panel.lines):
                    # short legends (the view's title names the quantity and the joint): a compare's
                    # legend is the variants, one line each
                    label = (root if len(panel.lines) == 1 else f"{root}: {line.label}") if multi else line.label
                    rec.log(
                        series_path(root, panel.key, joint, line.leaf),
                        rr.SeriesLines(
                            names=[label],
                            colors=[_color(st.index, li)],
                            widths=[1.0 if line.reference else 1.5],
                        ),
                        static=True,
                    )
            if panel.key == "error_deg":
                for joint in self._joints:
                    rec.log(
                        series_path(root, panel.key, joint, "events"),
                        rr.SeriesPoints(
                            names=[f"{root}: events" if multi else "events"],
                            colors=[[220, 40, 40, 255]],
                            markers=["up"],
                            marker_sizes=[6.0],
                        ),
                        static=True,
                    )

    def _flush(self, root: str, last: tuple[Record, int, int] | None = None) -> None:
        """Send the pending rows of ``root``, then rows ``start:stop`` of ``last`` (record, start, stop)."""
        st = self._state[root]
        pieces = [(r, 0, r.size) for r in st.pending] + ([last] if last is not None else [])
        st.pending = []
        if not pieces:
            return
        self._last_flush_wall = time.monotonic()
        names = ("t", "q", "qd", "qdd", "y", "qd_hat", "qdd_hat", "q_des", "r_h", "tau", "theta_hat", "J_hat",
                 "Fs_hat", "tau_dist")
        if len(pieces) == 1:  # views: a whole record sent at once is not copied
            fields = {name: pieces[0][0][name][pieces[0][1]:pieces[0][2]] for name in names}
        else:
            fields = {name: np.concatenate([r[name][a:b] for r, a, b in pieces]) for name in names}
        t = fields["t"]
        full_mask, st.full_bucket = _decimate(t, self.rate_hz, st.full_bucket)
        series_mask, st.series_bucket = _decimate(t, self.series_rate, st.series_bucket)
        display_mask, st.display_bucket = _decimate(t, self.display_rate, st.display_bucket)
        send = self._rec.send_columns
        full_fields = fields if full_mask.all() else {k: v[full_mask] for k, v in fields.items()}
        full_idx = _time_column(full_fields["t"])
        dec_t = t[series_mask]
        dec_idx = _time_column(dec_t)
        ref_t = np.array([t[0], t[-1]])
        ref_idx = _time_column(ref_t)
        dec_fields = {k: v[series_mask] for k, v in fields.items()}
        ref_fields = {k: v[[0, -1]] for k, v in fields.items()}
        for panel in PANELS:
            for line in panel.lines:
                if line.reference:
                    vals, idx = line.values(ref_fields, self.true_params), ref_idx
                elif panel.full_rate:
                    vals, idx = line.values(full_fields, self.true_params), full_idx
                else:
                    if len(dec_t) == 0:
                        continue
                    vals, idx = line.values(dec_fields, self.true_params), dec_idx
                if vals is None:
                    continue
                for j, joint in enumerate(self._joints):
                    send(
                        series_path(root, panel.key, joint, line.leaf),
                        indexes=idx,
                        columns=rr.Scalars.columns(scalars=np.ascontiguousarray(vals[:, j], dtype=float)),
                    )
        if display_mask.any():
            self._send_poses(root, t[display_mask], fields["q"][display_mask], fields["q_des"][display_mask])
        st.rows_logged += len(t)
        st.last_t = float(t[-1])

    def _send_poses(self, root: str, t: np.ndarray, q: np.ndarray, q_des: np.ndarray) -> None:
        paths = self._paths
        idx = _time_column(t)
        for prefix, angles in ((f"/{root}/world", q), (f"/{root}/world/ghost", q_des)):
            finite = np.where(np.isfinite(angles), angles, 0.0)
            trans, quat = self._kin.relative_poses(finite)
            for b in range(1, self.model.nbody):
                self._rec.send_columns(
                    f"{prefix}/{paths[b]}",
                    indexes=idx,
                    columns=rr.Transform3D.columns(translation=trans[:, b], quaternion=_quat_xyzw(quat[:, b])),
                )


def write_recording(
    path: str | Path,
    model: mujoco.MjModel,
    records: Mapping[str, Record],
    *,
    meta: Mapping[str, Any] | None = None,
    true_params: Mapping[str, np.ndarray] | None = None,
    events: Mapping[str, Iterable[Event]] | None = None,
    metrics: Mapping[str, Any] | None = None,
    display_rate: float = DEFAULT_DISPLAY_RATE,
    series_rate: float | None = DEFAULT_SERIES_RATE,
    spawn: bool = False,
    connect: str | None = None,
    force: bool = False,
    chunk_seconds: float = DEFAULT_CHUNK_SECONDS,
) -> Path:
    """Write whole records (``{root: record}``) with their events and metrics; return the path."""
    with Recorder(
        path,
        model,
        roots=list(records),
        meta=meta,
        true_params=true_params,
        display_rate=display_rate,
        series_rate=series_rate,
        spawn=spawn,
        connect=connect,
        force=force,
        chunk_seconds=chunk_seconds,
    ) as rec:
        for root, record in records.items():
            rec.log_chunk(root, record, 0, record.size)
            if events and root in events:
                rec.log_events(root, events[root])
        return rec.finish(metrics)


# --------------------------------------------------------------------------------------
# Viewer
# --------------------------------------------------------------------------------------


_VULKAN_HINT = ("the viewer needs a GPU or software Vulkan; on Debian/Ubuntu: "
                "sudo apt-get install mesa-vulkan-drivers")


def display_problem() -> str | None:
    """Why a viewer window cannot open here (Linux without DISPLAY/WAYLAND_DISPLAY), or None."""
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return "no display (neither DISPLAY nor WAYLAND_DISPLAY is set)"
    return None


def check_recording(path: str | Path) -> None:
    """Raise a one-line :class:`UserError` unless ``path`` is a whole Rerun recording with a ``sim_time`` timeline.

    Reads the file's header and footer (a stub, a truncated file left by a ``kill -9``
    or any other file fails in milliseconds), not its data.
    """
    p = Path(path)
    if not p.is_file():
        raise UserError(f"{p}: recording not found")
    if p.suffix != ".rrd":
        raise UserError(f"{p}: not a Rerun recording (.rrd)")
    if not any(TIMELINE in t for t in _timelines(p)):
        raise UserError(f"{p}: recording holds no {TIMELINE} data (an empty or interrupted recording)")


def _timelines(p: Path) -> set[str]:
    """The timelines of the whole recording at ``p``; a one-line :class:`UserError` if it is not one."""
    from rerun.chunk import RrdReader

    try:
        with open(p, "rb") as f:
            head = f.read(4)
    except OSError as exc:
        raise UserError(f"{p}: cannot read: {exc.strerror}") from None
    if head[:3] != b"RRF":
        raise UserError(f"{p}: not a Rerun recording (no RRF header)")
    import warnings

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "no footer": reported below as incomplete
            store = RrdReader(p).store()
        return {str(c) for c in store.schema().index_columns()}
    except Exception as exc:  # noqa: BLE001 - rerun raises RuntimeError/ValueError with a long text
        reason = " ".join(str(exc).split()).replace(f"Failed to read RRD file at {p}: ", "")
        raise UserError(f"{p}: incomplete or corrupt recording ({reason[:160]})") from None


def _viewer_env() -> dict[str, str]:
    """The viewer's environment: without the CLI's RUST_LOG=off (the viewer's log is how we see it start)."""
    env = dict(os.environ)
    if env.get("RUST_LOG") == "off":
        del env["RUST_LOG"]
    return env


def view(path: str | Path) -> subprocess.Popen[bytes]:
    """Open a recording in the Rerun viewer, as a detached subprocess; return it."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"{path}: no such recording")
    return subprocess.Popen([_rerun_executable(), str(path)], start_new_session=True, env=_viewer_env())


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class HeadlessViewer:
    """A headless Rerun viewer subprocess of a given window size, with a ViewerClient.

    Raises :class:`GraphicsUnavailable` when the viewer finds no graphics adapter.
    """

    def __init__(self, width: int = 1600, height: int = 900, *, welcome_screen: bool = True,
                 timeout: float = 30.0) -> None:
        from rerun.experimental import ViewerClient

        self.port = _free_port()
        self.url = f"rerun+http://127.0.0.1:{self.port}/proxy"
        self._log = tempfile.TemporaryFile()
        cmd = [_rerun_executable(), "--headless", "--window-size", f"{int(width)}x{int(height)}",
               "--port", str(self.port)]
        if not welcome_screen:
            cmd.append("--hide-welcome-screen")
        env = dict(_viewer_env(), RERUN_APP_ONLY="true")
        self.process = subprocess.Popen(cmd, stdout=self._log, stderr=subprocess.STDOUT, env=env,
                                        start_new_session=True)
        # Ready once it answers and has painted its first frame ("Headless viewer running at
        # WxH" in its log; 5 s of answering without that line also counts). A viewer without
        # a graphics adapter answers briefly, then panics on its first frame.
        deadline = time.monotonic() + timeout
        answered: float | None = None
        while True:
            if self.process.poll() is not None:
                text = self.output()
                self.close()
                if any(w in text.lower() for w in _NO_GRAPHICS):
                    raise GraphicsUnavailable(f"headless viewer: no graphics adapter; {_VULKAN_HINT}")
                raise UserError(f"headless viewer exited with {self.process.returncode}: {_panic_line(text)}")
            if answered is None:
                try:
                    self.client = ViewerClient(self.url)
                    self.client.get_state()
                    answered = time.monotonic()
                except Exception:  # noqa: BLE001 - not up yet
                    pass
            if answered is not None and ("Headless viewer running" in self.output()
                                         or time.monotonic() - answered > 5.0):
                break
            if time.monotonic() > deadline:
                self.close()
                raise UserError(f"headless viewer not ready within {timeout:g} s")
            time.sleep(0.1)

    def output(self) -> str:
        """Everything the viewer printed so far."""
        self._log.seek(0)
        return self._log.read().decode(errors="replace")

    def close(self) -> None:
        """Terminate the viewer (its process group) and wait for it."""
        if self.process.poll() is None:
            try:
                os.killpg(self.process.pid, signal.SIGTERM)
                self.process.wait(timeout=10)
            except (ProcessLookupError, subprocess.TimeoutExpired):
                try:
                    os.killpg(self.process.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                self.process.wait(timeout=10)
        self._log.close()

    def __enter__(self) -> HeadlessViewer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


_NO_GRAPHICS = ("no graphics adapter", "failed to get render context")


def _panic_line(text: str) -> str:
    """The viewer's panic message, else its last line of output."""
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    for ln in lines:
        if "panicked" in ln:
            return ln[-300:]
    return lines[-1][-300:] if lines else "no output"


def screenshot(
    rrd_path: str | Path, png_path: str | Path, width: int = 1600, height: int = 900, *, timeout: float = 60.0
) -> list[str]:
    """Open a recording in a headless viewer, wait until it is loaded, save a PNG.

    The time cursor is put at the end of ``sim_time``. Returns the names of the views
    the viewer shows (the blueprint's). Raises :class:`GraphicsUnavailable` where no
    graphics adapter exists (on a machine without a GPU, Mesa's software Vulkan —
    Debian ``mesa-vulkan-drivers`` — is enough).
    """
    rrd = Path(rrd_path).resolve()
    png = Path(png_path).resolve()
    check_recording(rrd)
    if not png.parent.is_dir():
        raise UserError(f"{png_path}: directory {png.parent} does not exist")
    with HeadlessViewer(width, height, welcome_screen=False, timeout=timeout) as viewer:
        client = viewer.client
        client.open(str(rrd))
        deadline = time.monotonic() + timeout
        while True:
            state = client.get_state()
            loaded = not state.loading and any(r.timelines for r in state.recordings)
            if loaded and state.views:
                break
            if time.monotonic() > deadline:
                raise UserError(f"{rrd}: not loaded in the viewer within {timeout:g} s")
            time.sleep(0.1)
        for rec in state.recordings:
            for tl in rec.timelines:
                if tl.name == TIMELINE and tl.end is not None:
                    client.set_time(TIMELINE, duration=np.timedelta64(int(tl.end), "ns"), play_state="paused")
        client.save_screenshot(str(png))  # paints first (blocks until saved)
        time.sleep(0.5)
        client.save_screenshot(str(png))  # again, once the views have laid out and fetched
        return [v.name for v in client.get_state().views]
