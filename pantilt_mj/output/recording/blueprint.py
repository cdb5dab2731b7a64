"""What a recording shows and where: the figure panels (entity paths, lines, units, rates) and the
default blueprint (3D views and events on the left, the panels in tabs).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Callable

import mujoco
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from ...control.signals import Signal


TIMELINE = "sim_time"
DEG = 180.0 / np.pi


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


def _f(name: str, scale: float = 1.0) -> Callable[..., np.ndarray | None]:
    """A line of record field or signal ``name`` (None for a root whose record lacks it)."""
    return lambda fields, _true: fields[name] * scale if name in fields else None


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
TAB_CONTROLLER = "Controller signals"
TABS = (TAB_PAPER, TAB_ESTIMATES, TAB_OBSERVER, TAB_INTERNALS, TAB_CONTROLLER)

# The paper's figures of a controller's signals, by signal name (the hybrid law's; Slotine-Li's Ĵ and F̂s
# share the estimate panels); every other signal gets a panel of its own under its name (signal_panel).
_FIGURE_PANELS: dict[str, Panel] = {
    "theta_hat": Panel("theta_hat_Nm", "Figs 8-9: learning feedforward ϑ̂ [N·m]", TAB_PAPER,
                       (Line("", "ϑ̂", _f("theta_hat")),)),
    "Fs_hat": Panel("Fs_Nm", "Figs 10-11: static friction F̂s [N·m]", TAB_ESTIMATES,
                    (Line("estimate", "F̂s", _f("Fs_hat")), Line("true", "Fs true", _true("Fs"), reference=True))),
    "J_hat": Panel("J_kgm2", "Figs 12-13: motor inertia Ĵ [kg·m²]", TAB_ESTIMATES,
                   (Line("estimate", "Ĵ", _f("J_hat")), Line("true", "J true", _true("J"), reference=True))),
}


def signal_panel(sig: Signal) -> Panel:
    """The panel of one controller signal: a paper figure's (``theta_hat``, ``Fs_hat``, ``J_hat``), else
    ``/<root>/series/<name>/<joint>`` in the controller tab, titled with its meaning and unit."""
    key = sig.name if all(p.key != sig.name for p in PANELS) else f"signal_{sig.name}"
    return _FIGURE_PANELS.get(sig.name) or Panel(key, f"{sig.name}: {sig.meaning} [{sig.unit}]",
                                                 TAB_CONTROLLER, (Line("", sig.name, _f(sig.name)),))


def panels(signals: Iterable[Signal] = ()) -> tuple[Panel, ...]:
    """Every panel of a recording whose controllers record ``signals``: :data:`PANELS`, then one per signal."""
    return PANELS + tuple(signal_panel(s) for s in signals)
# Line colours: one hue per root (compare: root 0 blue, root 1 orange, ...); the second
# line of a panel (truth / reference) in a lighter shade of it.
_ROOT_COLORS = np.array(
    [[31, 119, 180], [255, 127, 14], [44, 160, 44], [214, 39, 40], [148, 103, 189], [140, 86, 75]], dtype=float
)


def line_color(root_index: int, line_index: int) -> list[int]:
    base = _ROOT_COLORS[root_index % len(_ROOT_COLORS)]
    if line_index > 0:
        base = base + (255.0 - base) * 0.55
    return [int(round(c)) for c in base] + [255]


def series_path(root: str, panel: str, joint: str, leaf: str = "") -> str:
    """Entity path of one series, e.g. ``/run/series/error_deg/pan``."""
    path = f"/{root}/series/{panel}/{joint}"
    return f"{path}/{leaf}" if leaf else path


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
                   duration: float | None = None, signals: Iterable[Signal] = ()) -> rrb.Blueprint:
    """The default layout: 3D views and events on the left, the figure panels in tabs.

    Every figure view overlays all roots (compare: AFB and no-AFB on the same error and
    torque plots); one view per joint, pan in the left column, tilt in the right. The
    plots show the whole run, [0, ``duration``] s. With several roots the legend (one
    colour per root) is drawn only on the desired-trajectory plots, the same for every
    root, so that no legend hides a trace that differs; a second line of a panel (truth,
    true value) is a lighter shade of its root's colour, as the view's title says. ``signals``: the
    controllers' signals (:func:`panels`); a tab without a panel is left out.
    """
    multi = len(roots) > 1
    tabs = []
    every = panels(signals)
    for tab in TABS:
        views = []
        for panel in (p for p in every if p.tab == tab):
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
        if views:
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
