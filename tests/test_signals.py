"""Controllers own their signals: each kind's declared signals are its record columns, metrics, compare.json
entries and recording panels, under their own names; no kind writes another's column."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pantilt_mj.control.base import KINDS
from pantilt_mj.runner import build_loop
from pantilt_mj.scenario.schema import load_scenario
from pantilt_mj.sim.record import FIELDS, Record
from test_recording import series  # tests/ is on sys.path

CLI = [sys.executable, "-m", "pantilt_mj.cli"]

# a user's PD that records two signals of its own: the P and the D term
TWO_SIGNALS = '''import numpy as np

class PD:
    reads_acceleration = False
    signals = (("p_term", "N·m", "proportional term Kp e"), ("d_term", "N·m", "derivative term Kd ė"))

    def __init__(self, ctx):
        self.n = ctx.n

    def reset(self):
        pass

    def step(self, k, est, des):
        p = 800.0 * (des[0] - est[0])
        d = 40.0 * (des[1] - est[1])
        return p + d, np.stack([p, d])
'''


def _write(tmp_path: Path, module: str, body: str) -> Path:
    (tmp_path / "two.py").write_text(module)
    p = tmp_path / "s.toml"
    p.write_text('description = "x"\nsimulation = { duration = 0.3 }\n' + body)
    return p


@pytest.mark.slow
def test_a_user_controllers_two_signals_reach_metrics_compare_and_the_recording(tmp_path: Path) -> None:
    p = _write(tmp_path, TWO_SIGNALS, '[variants.mine]\ncontroller = { kind = "two:PD" }\n'
                                      '[variants.pd]\ncontroller = { kind = "pd" }\n[compare]\nbaseline = "pd"\n')
    out = tmp_path / "out"
    r = subprocess.run([*CLI, "compare", str(p), "--out", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    m = json.loads((out / "s" / "mine" / "metrics.json").read_text())
    assert list(m["signals"]) == ["p_term", "d_term"]
    assert m["signals"]["p_term"]["unit"] == "N·m" and m["signals"]["d_term"]["meaning"] == "derivative term Kd ė"
    c = json.loads((out / "s" / "compare.json").read_text())
    assert c["variants"]["mine"]["signals"] == m["signals"]
    assert list(c["variants"]["pd"]["signals"]) == ["G_hat"]  # the built-in PD records its own signal
    rrd = next(out.glob("s/*.rrd"))
    t, v = series(rrd, "/mine/series/p_term/pan")
    _, d = series(rrd, "/mine/series/d_term/tilt")
    assert len(t) > 10 and np.all(np.isfinite(v)) and np.all(np.isfinite(d))
    # the values are the run's: within the metrics' range of that signal and axis
    lo, hi = (m["signals"]["p_term"]["axes"]["pan"][k] for k in ("min", "max"))
    assert lo < hi and np.all((v >= lo) & (v <= hi))


def test_signals_are_per_kind_and_the_hybrid_laws_theta_hat_keeps_its_name(tmp_path: Path) -> None:
    kinds = list(KINDS)
    body = "simulation = { duration = 0.05 }\n" + "".join(
        f'[variants.{k}]\n' + ("afb = true\n" if k == "hybrid" else "") + f'controller = {{ kind = "{k}" }}\n'
        for k in kinds)
    (tmp_path / "s.toml").write_text('description = "x"\n' + body)
    sc = load_scenario(tmp_path / "s.toml")
    for k in kinds:
        loop = build_loop(sc, k)
        rec = loop.run().record
        assert rec.signals == KINDS[k].signals, k
        assert rec.names == (*FIELDS, *(s.name for s in KINDS[k].signals)), k
        assert ("theta_hat" in rec) == (k in ("hybrid", "repetitive")), k
        for s in rec.signals:  # every declared signal is written; J_hat is NaN without a J column (repetitive)
            assert np.any(np.isfinite(rec[s.name])) == ((k, s.name) != ("repetitive", "J_hat")), (k, s.name)


def test_a_record_reads_a_missing_signal_as_nan_by_get_only() -> None:
    rec = Record(n=2, capacity=3)
    rec.size = 3
    assert "theta_hat" not in rec and np.all(np.isnan(rec.get("theta_hat")))
    with pytest.raises(KeyError):
        rec["theta_hat"]


@pytest.mark.slow
@pytest.mark.parametrize("decl, why", [
    ('(("tau", "N·m", "clash"),)', "signal name 'tau' is taken by a record field"),
    ('(("a b", "N·m", "x"),)', "signal name 'a b' must be an identifier"),
    ('(("a", "N·m"),)', "each signal is (name, unit, meaning)"),
    ('(("a", "1", "x"), ("a", "1", "y"))', "signal name 'a' is taken"),
])
def test_a_bad_signal_declaration_is_a_one_line_error(tmp_path: Path, decl: str, why: str) -> None:
    p = _write(tmp_path, TWO_SIGNALS.replace(
        'signals = (("p_term", "N·m", "proportional term Kp e"), ("d_term", "N·m", "derivative term Kd ė"))',
        f"signals = {decl}"), '[variants.mine]\ncontroller = { kind = "two:PD" }\n')
    r = subprocess.run([*CLI, "run", str(p), "--no-record", "--out", str(tmp_path / "out")],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert why in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
