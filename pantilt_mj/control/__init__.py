"""The control layer: the controller interface and the kinds' registry (`base`), what a kind is (`kind`),
its compiled kernel's C entry (`kernel`), what it records (`signals`), the hybrid law (`hybrid`,
eq 14, 20-25, 33) and the textbook baselines (`baselines`). Imports the plant layer and the
ground floor (sensing is allowed, the simulation and MuJoCo never): a controller sees arrays, not a plant.
"""

from .base import (KINDS, BaselineLaw, ControllerContext, KernelLaw, KindInfo, Tunable, UserController,
                   baseline_gains, kind_keys, load_user_controller, register_kind, tunables)
from .kernel import kernel_entry
from .hybrid import G_TAUMAX
from .signals import Signal

__all__ = ["G_TAUMAX", "KINDS", "KindInfo", "BaselineLaw", "ControllerContext", "KernelLaw", "Signal", "Tunable",
           "UserController", "baseline_gains", "kernel_entry", "kind_keys", "load_user_controller", "register_kind",
           "tunables"]
