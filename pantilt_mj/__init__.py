"""pantilt-mj: a MuJoCo testbed for the acceleration-based hybrid learning-adaptive controller of Han & Unel.

The package is in layers (plant, sensing, control, sim, scenario, output, runner, analysis, sweep, cli);
pantilt_mj/README.md says what each is for, what it may import, and where one control tick goes.
"""

from .kernel_cache import ensure_fresh as _ensure_fresh

__version__ = "0.1.0"

_ensure_fresh()  # numba's cached tick must never outlive a change to a kernel it inlines
