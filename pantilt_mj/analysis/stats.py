"""Paired statistics of two controllers' metrics: log-ratio intervals, win rates and Holm's correction. No I/O.

A comparison of variant A with variant B on one metric (lower is better: an
error, a torque) pairs their runs by (point, seed) and works on the paired
log-ratios ``d_i = ln(a_i / b_i)``: the estimate is the geometric mean ratio
``exp(mean d)`` and its interval is ``exp`` of an interval for ``mean d``,
chosen by n, the number of pairs:

* ``n < MIN_N``: no interval ("n too small");
* ``MIN_N <= n < BCA_MIN_N``: Student-t on the paired log-ratios,
  ``mean d ± t(n−1) · sd d / √n``;
* ``n >= BCA_MIN_N``: BCa bootstrap (``scipy.stats.bootstrap``, seeded, so a
  report is deterministic).

Why the switch at ``BCA_MIN_N``: a bootstrap interval of a mean behaves like a
z-interval with the variance divided by n, so it is too narrow at small n (on
normal log-ratios, 81 % coverage at n = 4, 89 % at n = 8, 93 % at n = 16-32 for a
nominal 95 %); Student-t is exact there when the log-ratios are roughly normal.
From ``BCA_MIN_N`` pairs on the BCa interval's skewness correction is worth
having and its shortfall is below half a point. ``tests/test_stats.py``
measures the coverage by simulation.

Holm's step-down correction (:func:`holm`) is done with the intervals
themselves (no separate test): at step k the comparisons not yet decided are
recomputed at confidence ``1 − α/(m − k)``; those whose interval excludes 1
hold, and the step repeats with the larger level until none is added.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
from scipy import stats

__all__ = ["MIN_N", "BCA_MIN_N", "CONFIDENCE", "N_RESAMPLES", "BOOTSTRAP_SEED", "Interval", "log_ratios",
           "interval", "intervals", "holm", "method_for"]

MIN_N = 3          # fewer pairs: no interval
BCA_MIN_N = 50     # from this many pairs: BCa bootstrap; below: Student-t
CONFIDENCE = 0.95
N_RESAMPLES = 9999
BOOTSTRAP_SEED = 20240601


@dataclass(frozen=True)
class Interval:
    """A paired comparison's estimate: ``method`` ("t", "BCa" or "n too small"), pairs ``n``, the geometric
    mean ratio and its interval (ratios, dimensionless; None when n is too small), and the wins (pairs with
    ratio below 1)."""

    method: str
    n: int
    ratio: float | None
    lo: float | None
    hi: float | None
    wins: int

    @property
    def win_rate(self) -> float | None:
        return self.wins / self.n if self.n else None

    @property
    def excludes_one(self) -> bool:
        return self.lo is not None and self.hi is not None and (self.hi < 1.0 or self.lo > 1.0)


def method_for(n: int) -> str:
    """The interval method used at ``n`` pairs."""
    return "n too small" if n < MIN_N else ("t" if n < BCA_MIN_N else "BCa")


def log_ratios(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``ln(a / b)`` per pair, shape (n,); pairs where either value is not a finite positive number are dropped."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    ok = np.isfinite(a) & np.isfinite(b) & (a > 0) & (b > 0)
    return np.log(a[ok]) - np.log(b[ok])


def intervals(d: np.ndarray, confidence: float = CONFIDENCE, n_resamples: int = N_RESAMPLES,
              seed: int = BOOTSTRAP_SEED) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Interval of ``mean d`` along the last axis of ``d`` (shape (..., n), log-ratios), vectorised over the
    leading axes: (mean, lo, hi), each of shape (...), on the log scale; NaN when n < MIN_N."""
    d = np.asarray(d, dtype=float)
    n = d.shape[-1]
    mean = d.mean(axis=-1) if n else np.full(d.shape[:-1], np.nan)
    if n < MIN_N:
        nan = np.full(d.shape[:-1], np.nan)
        return mean, nan, nan.copy()
    spread = np.ptp(d, axis=-1) > 0
    if n < BCA_MIN_N:
        half = stats.t.ppf(0.5 + confidence / 2, n - 1) * d.std(axis=-1, ddof=1) / math.sqrt(n)
        return mean, mean - half, mean + half
    lo, hi = mean.copy(), mean.copy()  # all pairs equal: the interval is the point
    if spread.any():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = stats.bootstrap((d[spread],), np.mean, axis=-1, n_resamples=n_resamples,
                                  confidence_level=confidence, method="BCa", vectorized=True,
                                  batch=max(1, 20_000_000 // max(1, d[spread].size)),
                                  rng=np.random.default_rng(seed))
        lo[spread], hi[spread] = res.confidence_interval.low, res.confidence_interval.high
    return mean, lo, hi


def interval(d: np.ndarray, confidence: float = CONFIDENCE) -> Interval:
    """The :class:`Interval` of the paired log-ratios ``d`` (shape (n,)) at ``confidence``."""
    d = np.asarray(d, dtype=float)
    n = len(d)
    wins = int(np.sum(d < 0))
    if n == 0:
        return Interval(method_for(0), 0, None, None, None, 0)
    mean, lo, hi = (float(x) for x in intervals(d, confidence))
    if n < MIN_N or not (math.isfinite(lo) and math.isfinite(hi)):
        return Interval(method_for(n), n, math.exp(mean), None, None, wins)
    return Interval(method_for(n), n, math.exp(mean), math.exp(lo), math.exp(hi), wins)


def holm(samples: list[np.ndarray], alpha: float = 1 - CONFIDENCE) -> list[bool]:
    """Which of the m comparisons (each its paired log-ratios) hold after Holm's step-down correction at
    family-wise error ``alpha``: see the module docstring."""
    m = len(samples)
    held = [False] * m
    k = 0
    while k < m:
        level = 1 - alpha / (m - k)
        new = [i for i in range(m) if not held[i] and interval(samples[i], level).excludes_one]
        if not new:
            break
        for i in new:
            held[i] = True
        k += len(new)
    return held
