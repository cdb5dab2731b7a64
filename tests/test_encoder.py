"""Encoder emulation: quantization by counting, latency, faults, noise, validation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pantilt_mj.sensing.encoder import (
    ENC_CPR,
    ENC_HOLD,
    ENC_NOISE,
    ENC_NPARAMS,
    ENC_OFFSET,
    Encoder,
    EncoderConfig,
    encoder_read,
)
from pantilt_mj.errors import UserError

CPR = 16384
STEP = 2 * math.pi / CPR


def _series(enc: Encoder, q: np.ndarray, noise: np.ndarray | None = None) -> np.ndarray:
    out = np.empty_like(q)
    for k in range(q.shape[0]):
        out[k] = enc.read(q[k], None if noise is None else noise[k])
    return out


def test_defaults_documented() -> None:
    c = EncoderConfig()
    assert (c.counts_per_rev, c.noise_counts, c.latency_samples) == (16384, 0.0, 0)
    assert c.resolution == pytest.approx(3.835e-4, rel=1e-3)
    enc = Encoder(c, n=2, seed=0)
    assert enc.params.shape == (ENC_NPARAMS,) and enc.buf.shape == (1, 2) and enc.head.dtype == np.int64
    assert enc.params[ENC_CPR] == 16384 and enc.params[ENC_NOISE] == 0 and enc.params[ENC_HOLD] == 0


def test_constant_angle_gives_constant_count() -> None:
    enc = Encoder(n=2)
    q = np.tile([0.1, -0.7], (50, 1))
    y = _series(enc, q)
    # 0.1 rad * 16384 / 2π = 260.76 -> 260 counts; -0.7 rad -> -1825.3 -> -1826 counts (floor).
    assert np.all(y[:, 0] == 260 * STEP)
    assert np.all(y[:, 1] == -1826 * STEP)


def test_ramp_gives_staircase_of_one_count() -> None:
    enc = Encoder(n=1)
    # 0.3 count per tick over 1000 ticks, offset by a third of a count so no
    # sample falls on a cell edge (nearest 1/30 count): steps of exactly one count.
    q = ((np.arange(1000) * 0.3 + 1 / 3) * STEP).reshape(-1, 1)
    y = _series(enc, q)[:, 0]
    d = np.diff(y)
    assert set(np.round(d / STEP, 9)) == {0.0, 1.0}
    assert np.allclose(d[d > 0], STEP, rtol=0, atol=1e-15)
    assert np.count_nonzero(d) == 300  # counts 0 .. 300 (999·0.3 + 1/3 = 300.03)
    assert np.all(y <= q[:, 0]) and np.all(q[:, 0] < y + STEP)


def test_floor_semantics_for_negative_angles() -> None:
    enc = Encoder(n=3)
    y = enc.read(np.array([-0.1 * STEP, -1.5 * STEP, 0.999 * STEP]))
    assert np.allclose(y, [-STEP, -2 * STEP, 0.0], rtol=0, atol=1e-18)


def test_latency_delays_by_exactly_l_samples() -> None:
    rng = np.random.default_rng(3)
    q = np.cumsum(rng.normal(0, 1e-3, (200, 2)), axis=0) + 0.4
    ref = _series(Encoder(EncoderConfig(latency_samples=0), 2), q)
    for L in (1, 3):
        enc = Encoder(EncoderConfig(latency_samples=L), 2)
        enc.reset(q[0])
        y = _series(enc, q)
        assert np.array_equal(y[L:], ref[:-L])
        assert np.array_equal(y[:L], np.tile(ref[0], (L, 1)))  # pipeline filled by reset(q0)


@pytest.mark.parametrize("L", [0, 2])
def test_hold_holds_last_output(L: int) -> None:
    """Dropout on ticks 10..19: output = the tick-9 output, whatever ``out`` holds.

    Ramp of 3 counts per tick, so the undelayed reading at tick k is 3k counts
    and the normal output is 3(k − L). The ring is frozen during the hold, so on
    resuming the L readings in flight (ticks 10−L .. 9) come out first, then
    the current one.
    """
    enc = Encoder(EncoderConfig(latency_samples=L), 1)
    q = (np.arange(40) * 3.0 + 0.5).reshape(-1, 1) * STEP
    y = np.empty(40)
    for k in range(40):
        enc.params[ENC_HOLD] = 1.0 if 10 <= k < 20 else 0.0
        if k == 15:
            enc.out[:] = 123.0  # garbage in out must not leak into a held read
        y[k] = enc.read(q[k])[0]
    counts = np.round(y / STEP).astype(int)
    assert counts[9] == 3 * (9 - L)
    assert np.all(counts[10:20] == counts[9])
    assert list(counts[20 : 20 + L]) == [3 * (10 - L + j) for j in range(L)]
    assert counts[20 + L] == 3 * 20
    assert counts[30] == 3 * (30 - L)


def test_offset_shifts_by_whole_counts() -> None:
    enc = Encoder(n=2)
    q = np.array([0.1, -0.2])
    base = enc.read(q).copy()
    enc.params[ENC_OFFSET] = 5.0
    assert np.allclose(enc.read(q) - base, 5 * STEP, rtol=0, atol=1e-15)
    enc.params[ENC_OFFSET] = -2.4  # rounded to whole counts
    assert np.allclose(enc.read(q) - base, -2 * STEP, rtol=0, atol=1e-15)
    enc.params[ENC_OFFSET] = 0.0
    assert np.array_equal(enc.read(q), base)


def test_resolution_change_at_runtime() -> None:
    enc = Encoder(n=1)
    enc.params[ENC_CPR] = 4096.0
    y = enc.read(np.array([0.1]))[0]
    assert y == math.floor(0.1 * 4096 / (2 * math.pi)) * 2 * math.pi / 4096 == 65 * 2 * math.pi / 4096


def test_noise_is_seeded_whole_counts_and_has_the_right_spread() -> None:
    cfg = EncoderConfig(noise_counts=2.0)
    q = np.full((4000, 2), 0.3 + 0.5 * STEP)
    a, b, c = Encoder(cfg, 2, seed=7), Encoder(cfg, 2, seed=7), Encoder(cfg, 2, seed=8)
    na, nb, nc = a.draw_noise(4000), b.draw_noise(4000), c.draw_noise(4000)
    assert np.array_equal(na, nb) and not np.array_equal(na, nc)
    ya, yb, yc = _series(a, q, na), _series(b, q, nb), _series(c, q, nc)
    assert np.array_equal(ya, yb) and not np.array_equal(ya, yc)
    dev = ya / STEP - math.floor(0.3 / STEP)
    assert np.allclose(dev, np.round(dev), rtol=0, atol=1e-6)  # whole counts
    # round(2 N(0,1)) has variance 4 + 1/12; 8000 samples -> about 1.6 % spread on the std.
    assert np.std(dev) == pytest.approx(math.sqrt(4 + 1 / 12), rel=0.06)
    assert abs(np.mean(dev)) < 0.15


def test_no_noise_draws_zeros_unless_asked() -> None:
    enc = Encoder(EncoderConfig(), 2, seed=1)
    assert np.array_equal(enc.draw_noise(5), np.zeros((5, 2)))
    assert np.any(enc.draw_noise(5, always=True) != 0)


def test_kernel_direct_call_matches_wrapper_and_nan_propagates() -> None:
    enc = Encoder(n=2)
    params = np.array([CPR, 0.0, 0.0, 0.0])
    buf, head, out = np.zeros((1, 2)), np.zeros(1, dtype=np.int64), np.zeros(2)
    q = np.array([1.234, np.nan])
    encoder_read(q, params, np.zeros(2), buf, head, out)
    assert out[0] == enc.read(np.array([1.234, 0.0]))[0]
    assert math.isnan(out[1])


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"counts_per_rev": 0}, "encoder.counts_per_rev"),
        ({"counts_per_rev": -16384}, "encoder.counts_per_rev"),
        ({"counts_per_rev": 1.5}, "encoder.counts_per_rev"),
        ({"counts_per_rev": True}, "encoder.counts_per_rev"),
        ({"noise_counts": -0.5}, "encoder.noise_counts"),
        ({"noise_counts": float("nan")}, "encoder.noise_counts"),
        ({"noise_counts": float("inf")}, "encoder.noise_counts"),
        ({"latency_samples": -1}, "encoder.latency_samples"),
        ({"latency_samples": 1.5}, "encoder.latency_samples"),
    ],
)
def test_bad_config_is_a_one_line_user_error(kwargs: dict, field: str) -> None:
    with pytest.raises(UserError) as info:
        EncoderConfig(**kwargs)
    msg = str(info.value)
    assert msg.startswith(field + ": ") and "\n" not in msg
    assert repr(next(iter(kwargs.values()))) in msg


def test_bad_joint_count() -> None:
    with pytest.raises(UserError, match="encoder.n"):
        Encoder(n=0)
