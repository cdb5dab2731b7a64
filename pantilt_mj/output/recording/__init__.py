"""Rerun recordings of a run: the 3D pan-tilt, the paper's figures as time series, a blueprint.

By job: ``geometry`` (the MJCF's geoms and body poses as Rerun 3D), ``blueprint`` (the panels and the
default layout), ``writer`` (:class:`Recorder`, :func:`write_recording`), ``properties`` (the run's
metadata as Rerun properties) and ``viewer`` (checking a file, the viewer, the headless viewer and
screenshots). This package is the only place that knows Rerun
(rerun-sdk 0.41). It is a pure I/O adapter: it reads a :class:`~pantilt_mj.sim.record.Record` (one
row per control tick, SI units) and writes an ``.rrd`` file; it computes nothing the controller or
the metrics need. See ``docs/recording.md`` for the entity paths and the blueprint.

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

from .blueprint import DEG, PANELS, TABS, TIMELINE, Line, Panel, make_blueprint, panels, series_path, signal_panel
from .geometry import body_paths, geom_archetypes, model_joints
from .viewer import (GraphicsUnavailable, HeadlessViewer, check_recording, display_problem, rerun_executable,
                     screenshot, view)
from .writer import (DEFAULT_DISPLAY_RATE, DEFAULT_SERIES_RATE, Recorder, min_recording_bytes, recording_bytes,
                     viewer_problem, write_recording)

__all__ = [
    "DEFAULT_DISPLAY_RATE",
    "DEFAULT_SERIES_RATE",
    "DEG",
    "GraphicsUnavailable",
    "HeadlessViewer",
    "Line",
    "PANELS",
    "Panel",
    "Recorder",
    "TABS",
    "TIMELINE",
    "body_paths",
    "check_recording",
    "display_problem",
    "geom_archetypes",
    "make_blueprint",
    "min_recording_bytes",
    "recording_bytes",
    "viewer_problem",
    "model_joints",
    "panels",
    "rerun_executable",
    "screenshot",
    "series_path",
    "signal_panel",
    "view",
    "write_recording",
]
