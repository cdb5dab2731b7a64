"""A compiled controller users bring: PD with gravity compensation whose step runs inside the compiled tick.

Loaded by ``examples/compiled_controller.toml`` as ``controller.kind = "compiled_controller:PD"`` (the file
sits beside the scenario). Unlike ``examples/custom_controller.py``, whose ``step`` the Python engine calls once
per tick, this class hands pantilt-mj a numba function with the fixed signature of
:mod:`pantilt_mj.control.compiled`; the tick kernel calls it through a cached C entry, on the compiled engine
as on the Python one, with no Python per tick. The arithmetic is the built-in ``pd``'s
(:func:`pantilt_mj.control.baselines.baseline_step`), so with the same gains it gives the built-in's record.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from pantilt_mj.control import ControllerContext

# params layout: Kp (n), Kd (n), then the gravity torque coefficient ½ m2 g l2 (N·m)
_KP, _KD, _GM = 0, 2, 4


@numba.njit(cache=True)
def pd_step(k: int, est: np.ndarray, des: np.ndarray, tau_max: np.ndarray, enc: np.ndarray, params: np.ndarray,
            state: np.ndarray, sig: np.ndarray, tau: np.ndarray) -> None:
    """τ = Kp (q_d − q̂) + Kd (q̇_d − q̂̇) + G(q̂), G = (0, ½ m2 g l2 cos q̂2) (eq 5); sig[0]: G (N·m)."""
    for j in range(est.shape[1]):
        e = des[0, j] - est[0, j]
        ed = des[1, j] - est[1, j]
        g = params[_GM] * math.cos(est[0, 1]) if j == 1 else 0.0
        tau[j] = params[_KP + j] * e + params[_KD + j] * ed + g
        sig[0, j] = g


class PD:
    """PD + gravity compensation; ``params``: Kp (N·m/rad) and Kd (N·m·s/rad), one entry per joint."""

    reads_acceleration = False
    signals = (("G_hat", "N·m", "gravity compensation Ĝ(q̂) (eq 5)"),)  # the built-in pd's
    compiled_step = pd_step

    def __init__(self, ctx: ControllerContext) -> None:
        p = ctx.params
        kp = np.asarray(p.get("Kp", [820.0, 182.0]), dtype=float)
        kd = np.asarray(p.get("Kd", [41.0, 13.0]), dtype=float)
        if kp.shape != (ctx.n,) or kd.shape != (ctx.n,):
            raise ValueError(f"params.Kp and params.Kd need {ctx.n} entries each")
        nom = ctx.nominal
        self.params = np.concatenate([kp, kd, [0.5 * nom.m2 * nom.g * nom.l2]])
        self.state = np.zeros(0)  # a PD keeps no state
