"""A built-in kind added the way docs/controllers.md shows: its own module (here, this file's top half) and
one registry call; it runs on both engines like any kind, and a kernel that raises ends the run cleanly."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numba
import numpy as np
import pytest

from pantilt_mj.control import KINDS, KernelLaw, KindInfo, Signal, kernel_entry, register_kind
from pantilt_mj.control.hybrid import G_TAUMAX
from pantilt_mj.runner import build_loop
from pantilt_mj.scenario.schema import load_scenario


# -- the toy kind's module: a PD without gravity compensation ------------------------------------------------
@numba.njit
def _pd_step(variant, k, est, des, gains, scal, int_e, mem, phi, out, sig):  # noqa: ANN001, ANN201
    for j in range(est.shape[1]):
        e, ed = des[0, j] - est[0, j], des[1, j] - est[1, j]
        tau = gains[0, j] * e + gains[1, j] * ed
        lim = gains[G_TAUMAX, j]
        out[0, j], out[1, j], out[2, j], out[3, j] = e, ed, min(max(tau, -lim), lim), tau
        sig[0, j] = gains[0, j] * e
    if variant == 1 and k == 30:
        out[0, 0] = 1 // (k - 30)  # the faulty variant: an integer division by zero at tick 30


TOY = KindInfo(kind=0, reads_acceleration=False, signals=(Signal("p_term", "N·m", "proportional term Kp e"),),
               keys=("Kp", "Kd"), entry=kernel_entry(_pd_step, cache=False),
               build=lambda ctx, keys: KernelLaw(TOY, ctx, np.stack([keys["Kp"], keys["Kd"]])))
# -- end of the toy kind's module -----------------------------------------------------------------------------
FAULTY = replace(TOY, kind=1, build=lambda ctx, keys: KernelLaw(FAULTY, ctx, np.stack([keys["Kp"], keys["Kd"]])))


@pytest.fixture(scope="module")
def toy():
    register_kind("toy_pd", TOY)  # the one registry line
    register_kind("toy_fault", FAULTY)
    yield
    del KINDS["toy_pd"], KINDS["toy_fault"]


def _scenario(tmp_path: Path, body: str) -> object:
    (tmp_path / "s.toml").write_text('description = "x"\nsimulation = { duration = 0.3 }\n' + body)
    return load_scenario(tmp_path / "s.toml")


def test_a_registered_kind_runs_on_both_engines_and_matches_the_builtin_it_copies(toy, tmp_path: Path) -> None:
    sc = _scenario(tmp_path, '[variants.toy]\ncontroller = { kind = "toy_pd", Kp = [800.0, 180.0] }\n'
                             '[variants.pd]\ncontroller = { kind = "pd", Kp = [800.0, 180.0], '
                             'gravity_compensation = false }\n')
    recs = {}
    for eng in ("compiled", "python"):
        loop = build_loop(sc, "toy")
        loop.engine = eng
        res = loop.run()
        assert res.status == "completed", res.reason
        recs[eng] = res.record
    assert np.array_equal(recs["compiled"].data, recs["python"].data, equal_nan=True)
    rec = recs["compiled"]
    assert rec.signals == TOY.signals and np.all(np.isfinite(rec["p_term"]))
    pd = build_loop(sc, "pd").run().record  # the same law, built in: the same motion and torque to the bit
    assert np.array_equal(rec["q"], pd["q"]) and np.array_equal(rec["tau"], pd["tau"])
    with pytest.raises(ValueError, match="must be a new identifier"):
        register_kind("pd", TOY)


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")  # numba prints the kernel's error
@pytest.mark.parametrize("engine", ["compiled", "python"])
def test_a_kernel_that_raises_ends_the_run_as_a_controller_fault(toy, tmp_path: Path, engine: str) -> None:
    sc = _scenario(tmp_path, '[variants.bad]\ncontroller = { kind = "toy_fault" }\n')
    loop = build_loop(sc, "bad")
    loop.engine = engine
    res = loop.run()
    # an exception in a kernel is the code's fault, not the loop's: 'failed' (issue 20), with the fault named
    assert res.status == "failed" and res.reason.startswith("controller fault"), res.reason
    assert res.record.size == 30 and np.all(loop.data.ctrl == 0.0)  # tick 30 is void: not recorded
