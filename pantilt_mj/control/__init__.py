"""The control layer: the controller interface and registry (`base`), the hybrid law (`hybrid`,
eq 14, 20-25, 33) and the textbook baselines (`baselines`). Imports the plant layer and the
ground floor (sensing is allowed, the simulation and MuJoCo never): a controller sees arrays, not a plant.
"""

from .base import (KINDS, BaselineLaw, ControllerContext, KindInfo, UserController, baseline_gains, control_step,
                   kind_keys, load_user_controller)

__all__ = ["KINDS", "KindInfo", "BaselineLaw", "ControllerContext", "UserController", "baseline_gains",
           "control_step", "kind_keys", "load_user_controller"]
