"""An angular-acceleration sensor: MuJoCo's joint acceleration through a documented sensor model.

``sensing.acceleration = "sensor"`` replaces the CHGO's q̂̈ by this reading (the observer still gives
q̂ and q̂̇); it stands for a pair of MEMS accelerometers on the link or a differentiated gyro. Per joint,
at every control tick k (before the controller runs)::

    raw[k]  = qacc of the joint, as MuJoCo left it after the last physics step (of tick k − 1)
    late[k] = raw[k − (L − 1)]                  L = latency_ticks ≥ 1 (1: the last step's q̈; 0 before)
    lag[k]  = lag[k − 1] + a (late[k] − lag[k − 1]),  a = 1 − exp(−2π f_c Δt)   (f_c = inf: a = 1)
    y[k]    = Δ round((lag[k] + bias + σ n[k]) / Δ)          (Δ = quantisation; 0: none)

with n[k] pre-drawn standard normals (seeded) and σ = noise_density · √(1 / (2Δt)): white noise of
one-sided density ``noise_density`` (rad/s²/√Hz) sampled at the control rate. The defaults are the
ideal sensor: no noise, no bias, unlimited bandwidth, one tick of latency (the acceleration of the
last physics step, what ``ClosedLoop.true_state`` feeds). ``pantilt_mj.analysis.linear`` models the
delay and the lag (``AxisLoop.acc_source``).

The per-tick work is the numba kernel :func:`accel_read`; its parameter vector (``ACC_*``) is a
plain array, like the encoder's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from ..errors import UserError

__all__ = ["ACC_SENSOR", "ACC_STD", "ACC_BIAS", "ACC_ALPHA", "ACC_LATENCY", "ACC_QUANT", "ACC_NPARAMS",
           "AccelSensorConfig", "AccelSensor", "accel_read", "SOURCES"]

ACC_SENSOR = 0  #: 1.0: the sensor feeds q̂̈; 0.0: the observer does (the kernel does nothing)
ACC_STD = 1  #: per-sample noise std σ (rad/s²)
ACC_BIAS = 2  #: bias (rad/s²)
ACC_ALPHA = 3  #: the first-order lag's weight a (1: no lag)
ACC_LATENCY = 4  #: latency L (ticks, ≥ 1)
ACC_QUANT = 5  #: quantisation step Δ (rad/s²; 0: none)
ACC_NPARAMS = 6

SOURCES = ("observer", "sensor")
#: stream of the sensor's noise draw, beside the encoder's (the scenario's seed) and the events'
_NOISE_STREAM = 0xACC


@njit(cache=True)
def accel_read(k: int, i: int, qacc: np.ndarray, dadr: np.ndarray, params: np.ndarray, state: np.ndarray,
               noise: np.ndarray, est: np.ndarray) -> None:
    """Tick k's reading into ``est[2]`` (rad/s², per joint), when ``params[ACC_SENSOR]`` is set.

    ``qacc``: MuJoCo's (nv,); ``dadr``: the joints' dof addresses; ``state`` (L + 1, n): the ring of raw
    readings (rows 0..L−1) and the lag's output (row L); ``noise`` (window ticks, n), or one row of zeros
    (a noiseless sensor), read at row ``i`` (tick k's row in the loop's window) modulo its length.
    """
    if params[ACC_SENSOR] == 0.0:
        return
    L = int(params[ACC_LATENCY])
    a = params[ACC_ALPHA]
    q = params[ACC_QUANT]
    row = i % noise.shape[0]
    for j in range(dadr.shape[0]):
        state[k % L, j] = qacc[dadr[j]]
        old = k - (L - 1)
        late = state[old % L, j] if old >= 0 else 0.0
        y = late if a == 1.0 else state[L, j] + a * (late - state[L, j])
        state[L, j] = y
        v = y + params[ACC_BIAS] + params[ACC_STD] * noise[row, j]
        if q > 0.0:
            v = q * np.floor(v / q + 0.5)
        est[2, j] = v


@dataclass(frozen=True)
class AccelSensorConfig:
    """The ``[sensing]`` section (SI units).

    source: "observer" (the CHGO's q̂̈, default) or "sensor"; noise_density: rad/s²/√Hz (0);
    bias: rad/s² (0); bandwidth_hz: the first-order lag's corner, Hz (inf: none); latency_ticks:
    control ticks, ≥ 1 (1); quantisation: rad/s² per step (0: none).
    """

    source: str = "observer"
    noise_density: float = 0.0
    bias: float = 0.0
    bandwidth_hz: float = math.inf
    latency_ticks: int = 1
    quantisation: float = 0.0

    def __post_init__(self) -> None:
        if self.source not in SOURCES:
            raise UserError(f"sensing.acceleration: must be one of {', '.join(SOURCES)}, got {self.source!r}")
        if not (math.isfinite(self.noise_density) and self.noise_density >= 0):
            raise UserError(f"sensing.noise_density: must be a finite number >= 0, got {self.noise_density!r}")
        if not math.isfinite(self.bias):
            raise UserError(f"sensing.bias: must be finite, got {self.bias!r}")
        if not self.bandwidth_hz > 0:
            raise UserError(f"sensing.bandwidth_hz: must be positive, got {self.bandwidth_hz!r}")
        if isinstance(self.latency_ticks, bool) or not isinstance(self.latency_ticks, (int, np.integer)) \
                or self.latency_ticks < 1:
            raise UserError(f"sensing.latency_ticks: must be an integer >= 1, got {self.latency_ticks!r}")
        if not (math.isfinite(self.quantisation) and self.quantisation >= 0):
            raise UserError(f"sensing.quantisation: must be a finite number >= 0, got {self.quantisation!r}")

    def alpha(self, dt: float) -> float:
        """The lag's weight a = 1 − exp(−2π f_c Δt) at control period ``dt`` (s); 1 without a lag."""
        return 1.0 if math.isinf(self.bandwidth_hz) else 1.0 - math.exp(-2.0 * math.pi * self.bandwidth_hz * dt)


class AccelSensor:
    """State and parameters around :func:`accel_read` for ``n`` joints at control period ``dt`` (s)."""

    def __init__(self, config: AccelSensorConfig | None = None, n: int = 2, dt: float = 1e-3,
                 seed: int = 0) -> None:
        self.config = config if config is not None else AccelSensorConfig()
        c = self.config
        self.n, self.dt, self.seed = int(n), float(dt), int(seed)
        self.params = np.zeros(ACC_NPARAMS)
        self.params[ACC_SENSOR] = float(c.source == "sensor")
        self.params[ACC_STD] = c.noise_density * math.sqrt(0.5 / self.dt)
        self.params[ACC_BIAS] = c.bias
        self.params[ACC_ALPHA] = c.alpha(self.dt)
        self.params[ACC_LATENCY] = float(c.latency_ticks)
        self.params[ACC_QUANT] = c.quantisation
        self.state = np.zeros((c.latency_ticks + 1, self.n))

    def reset(self) -> None:
        """Empty the latency ring and the lag (the plant starts at rest)."""
        self.state[:] = 0.0

    @property
    def noisy(self) -> bool:
        """Whether the sensor's readings have noise (else its noise is one row of zeros)."""
        return self.params[ACC_STD] != 0.0 and self.params[ACC_SENSOR] != 0.0

    def noise_stream(self) -> np.random.Generator:
        """The generator of the sensor's noise, at its start (seeded: the same stream at every call)."""
        return np.random.default_rng([self.seed, _NOISE_STREAM])

    def draw_noise(self, ticks: int, rng: np.random.Generator | None = None) -> np.ndarray:
        """The standard normals of ``ticks`` ticks, (ticks, n): the first of the stream, or the next ones of
        ``rng`` (a :meth:`noise_stream` drawn on window by window: the same numbers as one draw); one row
        of zeros when noiseless."""
        if not self.noisy:
            return np.zeros((1, self.n))
        return (self.noise_stream() if rng is None else rng).standard_normal((int(ticks), self.n))
