"""A controller users bring: PD with gravity compensation, written against pantilt_mj's public interface.

Loaded by ``examples/custom_controller.toml`` as ``controller.kind = "custom_controller:PD"``: pantilt-mj puts
the scenario file's folder first on the import path, so this file only has to sit beside the scenario (or be
importable from an installed package). The class is built from a
:class:`pantilt_mj.control.ControllerContext`; its gains come from the scenario's ``[controller.params]``.
The arithmetic is a numba-compiled function (``_pd``); the tick calls ``step`` from Python once per control
period (docs/controllers.md: what that costs against a built-in kind).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from pantilt_mj.control import ControllerContext, Tunable


@numba.njit(cache=True)
def _pd(est: np.ndarray, des: np.ndarray, kp: np.ndarray, kd: np.ndarray, gm: float, tau: np.ndarray) -> None:
    """τ = Kp (q_d − q̂) + Kd (q̇_d − q̂̇) + G(q̂); G: the tilt rod's gravity torque ½ m2 g l2 cos q2 (N·m)."""
    for j in range(est.shape[1]):
        tau[j] = kp[j] * (des[0, j] - est[0, j]) + kd[j] * (des[1, j] - est[1, j])
    tau[1] += gm * math.cos(est[0, 1])


class PD:
    """PD + gravity compensation; ``params``: Kp (N·m/rad) and Kd (N·m·s/rad), one entry per joint."""

    reads_acceleration = False
    # what `pantilt-mj tune` may set (keys of [controller.params]), log-uniform over these ranges
    tunable = (Tunable("Kp", (142.0, 32.2), (14200.0, 3220.0)), Tunable("Kd", (7.1, 2.3), (710.0, 230.0)))

    def __init__(self, ctx: ControllerContext) -> None:
        p = ctx.params
        self.kp = np.asarray(p.get("Kp", [820.0, 182.0]), dtype=float)
        self.kd = np.asarray(p.get("Kd", [41.0, 13.0]), dtype=float)
        if self.kp.shape != (ctx.n,) or self.kd.shape != (ctx.n,):
            raise ValueError(f"params.Kp and params.Kd need {ctx.n} entries each")
        nom = ctx.nominal
        self.gm = 0.5 * nom.m2 * nom.g * nom.l2
        self.tau = np.zeros(ctx.n)

    def reset(self) -> None:
        """No state to clear."""

    def step(self, k: int, est: np.ndarray, des: np.ndarray) -> np.ndarray:
        """τ (n,) N·m for tick k from the estimates and the desired motion, both (3, n)."""
        _pd(est, des, self.kp, self.kd, self.gm, self.tau)
        return self.tau
