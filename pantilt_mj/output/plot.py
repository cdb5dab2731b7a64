"""Learning curves as a PNG, from a finished ``compare.json`` (no simulation here).

Per axis, per period: RMS position error (deg) and RMS torque (N·m) of every
variant, one line each, the error on a log scale. The numbers are the
``rms_e_deg_per_period`` and ``rms_tau_per_period`` metrics (pantilt_mj.sim.metrics).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

from ..errors import UserError
from ..names import shown
from ..reading import read_text

__all__ = ["learning_curves"]


def _load(path: Path) -> dict:
    try:
        return json.loads(read_text(path, "compare.json"))
    except FileNotFoundError:
        raise UserError(f"{path}: compare.json not found") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise UserError(f"{path}: cannot read compare.json: {exc}") from None
    except RecursionError:
        raise UserError(f"{path}: cannot read compare.json: nested too deeply") from None


_KEYS = ("rms_e_deg_per_period", "rms_tau_per_period")
# An RMS is at least 0; above this matplotlib's tick arithmetic overflows (1e308 ends in a ValueError), and no
# run's RMS comes near it (a diverged run stops first).
_MAX_VALUE = 1e100


def _value(x: object) -> bool:
    """A number from 0 to _MAX_VALUE (compared exactly: an integer too large for a float is refused, not an error)."""
    return isinstance(x, (int, float)) and not isinstance(x, bool) and 0 <= x <= _MAX_VALUE


def _curves(path: Path, name: str, run: object) -> dict[str, tuple[list[float], list[float]]]:
    """A variant's per-period RMS e (deg) and RMS τ (N·m) per axis; a one-line UserError naming the key that
    is missing or malformed (a compare.json edited by hand, truncated or from an older version)."""
    out = {}
    for ax in ("pan", "tilt"):
        a = run.get("axes", {}).get(ax) if isinstance(run, dict) and isinstance(run.get("axes"), dict) else None
        if not isinstance(a, dict):
            raise UserError(f"{path}: variant {shown(name)}: axes.{ax}: missing or not a table")
        series = []
        for key in _KEYS:
            y = a.get(key)
            if key == "rms_tau_per_period" and y is None:
                raise UserError(f"{path}: variant {shown(name)} has no rms_tau_per_period (made by an older version)")
            if not (isinstance(y, list) and all(_value(x) for x in y)):
                raise UserError(f"{path}: variant {shown(name)}: axes.{ax}.{key}: not a list of numbers from 0 to "
                                f"{_MAX_VALUE:g}")
            series.append([float(x) for x in y])
        out[ax] = (series[0], series[1])
    return out


def learning_curves(compare_json: Path, png: Path, variants: Sequence[str] | None = None,
                    title: str | None = None) -> list[str]:
    """Write the per-period RMS e and RMS τ of ``variants`` (default: all) to ``png``; return the variants drawn."""
    summary = _load(compare_json)
    runs = summary.get("variants") if isinstance(summary, dict) else None
    if not isinstance(runs, dict) or not runs:
        raise UserError(f"{compare_json}: no variants in this compare.json")
    names = list(variants) if variants else list(runs)
    for n in names:
        if n not in runs:
            raise UserError(f"--variants: {shown(n)} is not in {compare_json} (has {shown(', '.join(runs), 200)})")
    curves = {n: _curves(compare_json, n, runs[n]) for n in names}
    if not any(curves[n][ax][0] for n in names for ax in ("pan", "tilt")):
        raise UserError(f"{compare_json}: no full period in these runs, nothing to plot")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axs = plt.subplots(2, 2, figsize=(12, 7.5), sharex=True, constrained_layout=True)
    styles = ["-", "--", "-.", ":"]
    for i, n in enumerate(names):
        label = runs[n].get("label")
        for col, ax_name in enumerate(("pan", "tilt")):
            for row, y in enumerate(curves[n][ax_name]):
                axs[row, col].plot(range(1, len(y) + 1), y, styles[(i // 10) % len(styles)], color=f"C{i % 10}",
                                   label=label if isinstance(label, str) and label else n, lw=1.4)
    for col, ax_name in enumerate(("pan", "tilt")):
        axs[0, col].set_title(f"{ax_name}: RMS e per period")
        axs[0, col].set_ylabel("RMS e (deg)")
        axs[0, col].set_yscale("log")
        axs[1, col].set_title(f"{ax_name}: RMS τ per period")
        axs[1, col].set_ylabel("RMS τ (N·m)")
        axs[1, col].set_xlabel("period")
        for row in range(2):
            axs[row, col].grid(True, which="both", alpha=0.3)
    axs[0, 0].legend(fontsize=8)
    fig.suptitle(title or f"{str(summary.get('scenario', ''))[:80]}: learning curves")
    try:
        fig.savefig(png, dpi=110, format="png")
    finally:
        plt.close(fig)
    return names
