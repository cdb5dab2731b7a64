"""`linear` for any controller (issue 20): the step's numerical linearisation against the built-in pd's analytic one."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from pantilt_mj.analysis.linear import analyse_axis, axis_loops, report
from pantilt_mj.control.baselines import B_KD, B_KP
from pantilt_mj.runner import build_loop
from pantilt_mj.scenario.schema import load_scenario
from test_user_controllers import PD

ROOT = Path(__file__).resolve().parent.parent


def _scenario(tmp_path: Path) -> object:
    for f in ("compiled_controller.py", "compiled_controller.toml"):
        (tmp_path / f).write_bytes((ROOT / "examples" / f).read_bytes())
    (tmp_path / "ctrl.py").write_text(PD.format(kp=[820.0, 182.0], kd=[41.0, 13.0]))
    text = (tmp_path / "compiled_controller.toml").read_text()
    (tmp_path / "compiled_controller.toml").write_text(text + '\n[variants.python]\ncontroller = { kind = "ctrl:C" }\n')
    return load_scenario(tmp_path / "compiled_controller.toml")


def test_numeric_linearisation_matches_the_analytic_pd_within_2_percent(tmp_path: Path) -> None:
    sc = _scenario(tmp_path)
    law = build_loop(sc, "pd", duration=0.001).law
    for variant in ("pd", "compiled", "python"):
        numeric = axis_loops(sc, variant, 0.0)
        for j, ax in enumerate(numeric):
            kp, kd = law.gains[B_KP, j], law.gains[B_KD, j]
            analytic = replace(ax, Gamma1=kp / kd, Lambda=kd)  # τ = Kp e + Kd ė: the pd's own gains
            assert abs(ax.Lambda * ax.Gamma1 / kp - 1) < 0.02 and abs(ax.Lambda / kd - 1) < 1e-6, variant
            pa, pn = (np.sort_complex(np.linalg.eigvals(_A(x))) for x in (analytic, ax))
            assert np.max(np.abs(pn - pa) / np.abs(pa)) < 0.02, (variant, ax.name)
            sa, sn = analyse_axis(analytic, 0.0), analyse_axis(ax, 0.0)
            assert abs(sn["sensitivity_peak"] / sa["sensitivity_peak"] - 1) < 0.02, (variant, ax.name)
    rep = report(sc, "compiled")
    assert rep["linearisation"].startswith("numeric") and rep["axes"]["pan"]["stable"]
    assert rep["axes"]["pan"]["learning_gain_peak"] is None and rep["step_gains"]["pan"]["k_v"] == 41.0


def _A(ax) -> np.ndarray:  # noqa: ANN001
    from pantilt_mj.analysis.linear import closed_loop

    return closed_loop(ax, 0.0).A
