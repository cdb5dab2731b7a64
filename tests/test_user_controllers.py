"""Users' controllers, first class (issue 20): loaded by path, told everything each tick, failures named as failures.

Short runs (under a simulated second); the CLI runs as a subprocess where the behaviour is the command's.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from marks import slow_but_the_first

from pantilt_mj.control.hybrid import G_TAUMAX
from pantilt_mj.errors import ScenarioError
from pantilt_mj.runner import build_loop, run_variant
from pantilt_mj.sim.record import FIELDS
from pantilt_mj.scenario.schema import load_scenario

CLI = [sys.executable, "-m", "pantilt_mj.cli"]

PD = '''import numpy as np


class C:
    """A PD with the gains given here: {kp}, {kd}."""

    reads_acceleration = False

    def __init__(self, ctx):
        self.kp, self.kd = np.array({kp}), np.array({kd})

    def reset(self):
        pass

    def step(self, k, est, des):
        return self.kp * (des[0] - est[0]) + self.kd * (des[1] - est[1])
'''


def _write(folder: Path, files: dict[str, str]) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        (folder / name).write_text(text)


def _coll(name: str) -> str:
    return (f'description = "{name}"\nsimulation = {{ duration = 0.3 }}\n'
            '[variants.mine]\ncontroller = { kind = "ctrl:C" }\n')


@pytest.mark.slow  # two compare subprocesses
def test_same_named_modules_in_two_folders_each_run_their_own(tmp_path: Path) -> None:
    """`compare f1/coll1.toml f2/coll2.toml`, each folder with its own ctrl.py defining C: each scenario gets its
    own controller's figures (the second file used to get the first's cached module)."""
    _write(tmp_path / "f1", {"ctrl.py": PD.format(kp=[820.0, 182.0], kd=[41.0, 13.0]), "coll1.toml": _coll("c1")})
    _write(tmp_path / "f2", {"ctrl.py": PD.format(kp=[200.0, 50.0], kd=[10.0, 3.0]), "coll2.toml": _coll("c2")})
    out = tmp_path / "out"
    p = subprocess.run([*CLI, "compare", "f1/coll1.toml", "f2/coll2.toml", "--no-record", "--out", str(out)],
                       cwd=tmp_path, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    both = {n: json.loads((out / n / "compare.json").read_text())["variants"]["mine"]["axes"]["pan"]["rms_e_deg"]
            for n in ("coll1", "coll2")}
    alone = {}
    for n, f in (("coll1", "f1/coll1.toml"), ("coll2", "f2/coll2.toml")):
        p = subprocess.run([*CLI, "run", f, "--no-record", "--out", str(tmp_path / f"alone_{n}")],
                           cwd=tmp_path, capture_output=True, text=True)
        assert p.returncode == 0, p.stderr
        alone[n] = json.loads((tmp_path / f"alone_{n}" / n / "mine" / "metrics.json").read_text())
    assert both["coll1"] != both["coll2"]  # two controllers, two answers
    for n in both:
        assert both[n] == alone[n]["axes"]["pan"]["rms_e_deg"]
    src = alone["coll2"]["controller_sources"]
    assert list(src) == [str((tmp_path / "f2" / "ctrl.py").resolve())]


def test_an_edited_module_is_loaded_afresh_in_the_same_process(tmp_path: Path) -> None:
    _write(tmp_path, {"ctrl.py": PD.format(kp=[820.0, 182.0], kd=[41.0, 13.0]), "s.toml": _coll("s")})
    sc = load_scenario(tmp_path / "s.toml")
    first = build_loop(sc, "mine").law.impl
    (tmp_path / "ctrl.py").write_text(PD.format(kp=[1.0, 1.0], kd=[1.0, 1.0]))
    second = build_loop(sc, "mine").law.impl
    assert first.kp[0] == 820.0 and second.kp[0] == 1.0
    assert type(first).__module__ != type(second).__module__


SEES = '''import numpy as np

BUILT = []


class C:
    reads_acceleration = False

    def __init__(self, ctx):
        BUILT.append(1)
        self.seen, self.cpr = [], ctx.counts_per_rev

    def reset(self):
        self.seen.clear()

    def step(self, k, est, des, io):
        self.seen.append((io.tau_max.copy(), io.encoder_counts.copy(), io.encoder_angle.copy()))
        return 820.0 * (des[0] - est[0]) + 41.0 * (des[1] - est[1])
'''


def test_a_user_controller_sees_a_torque_limit_event_on_its_tick_and_the_encoder(tmp_path: Path) -> None:
    _write(tmp_path, {"sees.py": SEES, "s.toml": 'description = "x"\nsimulation = { duration = 0.3 }\n'
                      '[variants.mine]\ncontroller = { kind = "sees:C" }\n'
                      '[[events]]\nkind = "torque_limit"\njoint = "pan"\nat = 0.1\nend = 0.2\nvalue = 5.0\n'})
    sc = load_scenario(tmp_path / "s.toml")
    loop = build_loop(sc, "mine")
    loop.run()
    seen = loop.law.impl.seen
    lim = np.array([s[0] for s in seen])
    k_on, k_off = round(0.1 / loop.control_dt), round(0.2 / loop.control_dt)
    assert lim[k_on - 1, 0] == 40.0 and lim[k_on, 0] == 5.0 and lim[k_off - 1, 0] == 5.0 and lim[k_off, 0] == 40.0
    assert np.all(lim[:, 1] == 10.0)
    rec = loop.record
    angle = np.array([s[2] for s in seen])
    counts = np.array([s[1] for s in seen])
    assert np.array_equal(angle, rec["y"])  # the reading the observer is fed, tick by tick
    assert np.array_equal(counts * (2 * math.pi / loop.law.impl.cpr), angle)
    assert np.all(counts == np.round(counts)) and np.ptp(counts[:, 0]) >= 3


def test_the_class_is_built_once_per_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """`run` checks every input before it writes (it builds the loop), then runs that same loop."""
    from pantilt_mj.cli import main

    _write(tmp_path, {"sees.py": SEES, "s.toml": 'description = "x"\nsimulation = { duration = 0.05 }\n'
                      '[variants.mine]\ncontroller = { kind = "sees:C" }\n'})
    monkeypatch.chdir(tmp_path)
    assert main(["run", "s.toml", "--no-record", "--out", "out"]) == 0
    (mod,) = [m for n, m in sys.modules.items() if n.startswith("pantilt_mj_user_") and n.endswith("_sees")
              and hasattr(m, "BUILT") and m.__file__ == str((tmp_path / "sees.py").resolve())]
    assert mod.BUILT == [1]


@pytest.mark.parametrize("body, status, reason", slow_but_the_first([
    ('        if k == 50:\n            raise ZeroDivisionError("boom")\n        return np.zeros(2)',
     "failed", "controller fault at tick 50: ZeroDivisionError: boom"),
    ("        return np.zeros(3)", "failed", "controller fault at tick 0: step returned shape (3,), expected (2,)"),
    ("        return np.full(2, np.nan if k >= 30 else 0.0)", "diverged",
     "controller fault at tick 30: step returned a non-finite"),
    ("        import sys\n        sys.exit(0)", "failed", "controller fault at tick 0: SystemExit: 0"),  # exit 0
    ("        import sys\n        sys.exit(3)", "failed", "controller fault at tick 0: SystemExit: 3"),
]))
def test_a_raising_step_is_a_failure_with_its_traceback(tmp_path: Path, body: str, status: str, reason: str) -> None:
    (tmp_path / "bad.py").write_text(
        "import numpy as np\n\nclass C:\n    reads_acceleration = False\n\n    def __init__(self, ctx):\n"
        "        pass\n\n    def reset(self):\n        pass\n\n    def step(self, k, est, des):\n" + body + "\n")
    (tmp_path / "s.toml").write_text('description = "x"\nsimulation = { duration = 0.2 }\n'
                                     '[variants.v]\ncontroller = { kind = "bad:C" }\n')
    p = subprocess.run([*CLI, "run", str(tmp_path / "s.toml"), "--no-record", "--out", str(tmp_path / "out")],
                       cwd=tmp_path.parent, capture_output=True, text=True)
    assert p.returncode == 3, p.stderr
    assert "Traceback" not in p.stderr
    line = [ln for ln in p.stderr.splitlines() if ln.startswith("s [v]")]
    assert line and f": {status} at t = " in line[0] and reason in line[0]
    m = json.loads((tmp_path / "out" / "s" / "v" / "metrics.json").read_text())
    assert m["status"] == status and m["reason"].startswith(reason)
    err = tmp_path / "out" / "s" / "v" / "error.txt"
    if status == "failed":
        text = err.read_text()
        assert reason in text or reason.split(": ", 1)[1] in text  # the reason, or the traceback's last line
        if "boom" in reason:
            assert text.startswith("Traceback") and 'raise ZeroDivisionError("boom")' in text
    else:
        assert not err.exists()


@pytest.mark.slow
def test_a_reset_that_raises_is_a_controller_fault_and_a_raising_property_a_one_line_refusal(tmp_path: Path) -> None:
    """Every call into a user's controller is inside the fault boundary: reset() raising ends the run failed at
    tick 0 (exit 3, error.txt with its traceback); a reads_acceleration property raising, or sys.exit in the
    constructor, refuses the run in one line (exit 2), no traceback."""
    def write(reset: str, prop: str = "    reads_acceleration = False\n", init: str = "        pass\n") -> None:
        (tmp_path / "bad.py").write_text(
            "import numpy as np\n\nclass C:\n" + prop + "\n    def __init__(self, ctx):\n" + init +
            "\n    def reset(self):\n" + reset + "\n    def step(self, k, est, des):\n        return np.zeros(2)\n")

    (tmp_path / "s.toml").write_text('description = "x"\nsimulation = { duration = 0.2 }\n'
                                     '[variants.v]\ncontroller = { kind = "bad:C" }\n')
    cmd = [*CLI, "run", str(tmp_path / "s.toml"), "--no-record", "--out", str(tmp_path / "out"), "--force"]
    write('        raise RuntimeError("nope")\n')
    p = subprocess.run(cmd, cwd=tmp_path.parent, capture_output=True, text=True)
    assert p.returncode == 3 and "Traceback" not in p.stderr, p.stderr
    m = json.loads((tmp_path / "out" / "s" / "v" / "metrics.json").read_text())
    assert m["status"] == "failed" and m["reason"] == "controller fault at tick 0: reset() raised RuntimeError: nope"
    assert 'raise RuntimeError("nope")' in (tmp_path / "out" / "s" / "v" / "error.txt").read_text()
    for prop, init in (('    @property\n    def reads_acceleration(self):\n        raise RuntimeError("prop")\n',
                        "        pass\n"),
                       ("    reads_acceleration = False\n", "        import sys\n        sys.exit(0)\n")):
        write("        pass\n", prop, init)
        p = subprocess.run(cmd, cwd=tmp_path.parent, capture_output=True, text=True)
        assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1, p.stderr
        assert "bad:C could not be built: " in p.stderr and "Traceback" not in p.stderr


def test_import_errors_and_unread_keys_name_the_full_key(tmp_path: Path) -> None:
    _write(tmp_path, {"s.toml": 'description = "x"\n[variants.mine2]\ncontroller = { kind = "nothere:C" }\n'})
    sc = load_scenario(tmp_path / "s.toml")
    with pytest.raises(ScenarioError, match=r"variants\.mine2\.controller\.kind: cannot import 'nothere'"):
        build_loop(sc, "mine2")
    _write(tmp_path, {"t.toml": 'description = "x"\n[controller]\nregressor = "desired"\n'
                      '[variants.p]\ncontroller = { kind = "pd" }\n'})
    with pytest.raises(ScenarioError, match=r"t\.toml: controller\.regressor: not a key of any variant's controller kind"):
        load_scenario(tmp_path / "t.toml")


def test_run_variant_reuses_a_built_loop(tmp_path: Path) -> None:
    _write(tmp_path, {"sees.py": SEES, "s.toml": 'description = "x"\nsimulation = { duration = 0.02 }\n'
                      '[variants.mine]\ncontroller = { kind = "sees:C" }\n'})
    sc = load_scenario(tmp_path / "s.toml")
    loop = build_loop(sc, "mine")
    vr = run_variant(sc, "mine", loop=loop)
    assert vr.loop is loop and vr.metrics["status"] == "completed"
    assert loop.law.gains[G_TAUMAX].tolist() == [40.0, 10.0]


ROOT = Path(__file__).resolve().parent.parent

PROBE = '''import numba
import numpy as np


@numba.njit(cache=True)
def probe(k, est, des, tau_max, enc, params, state, sig, tau):
    """A PD whose sig reports what the step is told: the limits (params[0] = 0), the encoder's angle (1) or
    counts (2); state[0] counts the ticks since reset."""
    state[0] += 1.0
    for j in range(est.shape[1]):
        tau[j] = 820.0 * (des[0, j] - est[0, j]) + 41.0 * (des[1, j] - est[1, j])
        sig[0, j] = tau_max[j] if params[0] == 0.0 else enc[int(params[0]) % 2, j]


class P:
    reads_acceleration = False
    signals = (("told", "", "what the step is told: limits, encoder angle or counts"),)
    compiled_step = probe

    def __init__(self, ctx):
        self.params = np.array([float(ctx.params["what"])])
        self.state = np.zeros(1)
'''


def _probe_scenario(tmp_path: Path) -> object:
    _write(tmp_path, {"probe.py": PROBE, "s.toml": 'description = "x"\nsimulation = { duration = 0.3 }\n'
                      + "".join(f'[variants.w{w}]\ncontroller = {{ kind = "probe:P", params = {{ what = {w} }} }}\n'
                                for w in range(3))
                      + '[[events]]\nkind = "torque_limit"\njoint = "pan"\nat = 0.1\nend = 0.2\nvalue = 5.0\n'})
    return load_scenario(tmp_path / "s.toml")


def test_the_compiled_example_equals_the_builtin_and_both_engines_agree_to_the_bit(tmp_path: Path) -> None:
    for f in ("compiled_controller.py", "compiled_controller.toml"):
        (tmp_path / f).write_bytes((ROOT / "examples" / f).read_bytes())
    sc = load_scenario(tmp_path / "compiled_controller.toml")
    recs = {}
    for v, engine in (("compiled", "compiled"), ("compiled", "python"), ("pd", "compiled")):
        sc.simulation.engine = engine
        vr = run_variant(sc, v, duration=0.5)
        assert vr.metrics["status"] == "completed" and vr.metrics["timing"]["engine"] == engine
        recs[v, engine] = vr.record
    a, b, c = recs["compiled", "compiled"], recs["compiled", "python"], recs["pd", "compiled"]
    assert np.array_equal(a.data[: a.size], b.data[: b.size], equal_nan=True)
    for f in [*(set(FIELDS) - {"r_h"}), "G_hat"]:  # the built-in's arithmetic (its r is ė + (Kp/Kd) e,
        assert np.array_equal(a[f], c[f], equal_nan=True), f  # a user's step's ė)


def test_a_compiled_step_sees_the_limits_on_the_events_tick_the_encoder_and_its_state(tmp_path: Path) -> None:
    sc = _probe_scenario(tmp_path)
    runs = {v: run_variant(sc, v) for v in sc.variants}
    dt = 1.0 / sc.simulation.control_rate
    lim = runs["w0"].record["told"]
    k_on, k_off = round(0.1 / dt), round(0.2 / dt)
    assert lim[k_on - 1, 0] == 40.0 and lim[k_on, 0] == 5.0 and lim[k_off - 1, 0] == 5.0 and lim[k_off, 0] == 40.0
    assert np.all(lim[:, 1] == 10.0)
    rec = runs["w1"].record
    assert np.array_equal(rec["told"], rec["y"])
    counts = runs["w2"].record["told"]
    assert np.array_equal(counts * (2 * math.pi / 16384), runs["w2"].record["y"])
    law = runs["w0"].loop.law
    assert law.phi[0] == runs["w0"].record.size  # the state: one increment per tick, from 0 at reset


RAISES = '''import numpy as np


class C:
    reads_acceleration = False

    def __init__(self, ctx):
        pass

    def reset(self):
        pass

    def step(self, k, est, des):
        if k == 5:
            raise RuntimeError("no")
        return np.zeros(2)
'''


def test_sweeps_record_user_code_count_failures_and_refuse_a_changed_module(
        tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    from pantilt_mj.cli import main
    from pantilt_mj.sweep.engine import _tasks, run_task
    from pantilt_mj.sweep.report import compute_report
    from pantilt_mj.sweep.spec import load_sweep
    from pantilt_mj.sweep.store import open_store, read_manifest

    _write(tmp_path, {"ctrl.py": RAISES, "base.toml": 'description = "x"\nsimulation = { duration = 0.05 }\n'
                      '[variants.bad]\ncontroller = { kind = "ctrl:C" }\n',
                      "sw.toml": 'base = "base.toml"\nseeds = 2\nbaseline = "bad"\n'})
    sweep = load_sweep(tmp_path / "sw.toml")
    out = tmp_path / "store"
    store = open_store(out, sweep, resume=False, force=False)
    for task in list(_tasks(sweep, store))[:1]:  # one row of two: an interrupted sweep
        store.add(run_task(task))
    store.close()
    manifest = read_manifest(out)
    ctrl = str((tmp_path / "ctrl.py").resolve())
    assert list(manifest["user_modules"]) == [ctrl] and len(manifest["package_sha256"]) == 64
    rep = compute_report(out)
    fails = rep["failures"]["bad"]
    assert fails["runs"] == 1 and fails["failed"] == 1 and fails["diverged"] == 0
    (tmp_path / "ctrl.py").write_text(RAISES.replace('"no"', '"changed"'))
    assert main(["sweep", str(tmp_path / "sw.toml"), "--out", str(out), "--resume"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"the controller module {ctrl} changed since the sweep started" in err


@pytest.mark.slow  # two run subprocesses, the first compiling the entry
def test_the_compiled_example_runs_from_a_copy_and_a_second_process_loads_its_cached_entry(tmp_path: Path) -> None:
    for f in ("compiled_controller.py", "compiled_controller.toml"):
        (tmp_path / f).write_bytes((ROOT / "examples" / f).read_bytes())
    for out in ("a", "b"):  # the first process compiles the entry and caches it beside the module; the second loads it
        p = subprocess.run([*CLI, "compare", "compiled_controller.toml", "--duration", "0.2", "--no-record",
                            "--out", out], cwd=tmp_path, capture_output=True, text=True)
        assert p.returncode == 0, p.stderr
        v = json.loads((tmp_path / out / "compiled_controller" / "compare.json").read_text())["variants"]
        assert v["compiled"]["axes"] == v["pd"]["axes"]
    assert list((tmp_path / "__pycache__").glob("pantilt_mj_entry_*.py"))


@pytest.mark.slow
def test_one_module_file_reached_two_ways_is_one_module_both_orders(tmp_path: Path) -> None:
    """compare loads compiled_controller.py from beside its scenario; another scenario elsewhere names it with
    the module on PYTHONPATH. Either order runs the controller: the file is one module (one name, one numba cache
    entry) whichever way it is reached (it said "compiled_step does not compile … No module named
    'pantilt_mj_user_…'" after the first)."""
    mine, other = tmp_path / "mine", tmp_path / "other"
    for order in ((mine, other), (other, mine)):
        for d in (mine, other):
            shutil.rmtree(d, ignore_errors=True)
            d.mkdir()
        for f in ("compiled_controller.py", "compiled_controller.toml"):
            (mine / f).write_bytes((ROOT / "examples" / f).read_bytes())
        (other / "elsewhere.toml").write_bytes((ROOT / "examples" / "compiled_controller.toml").read_bytes())
        for where in order:
            scenario = "compiled_controller.toml" if where == mine else "elsewhere.toml"
            env = {**os.environ, "PYTHONPATH": str(mine)} if where == other else dict(os.environ)
            p = subprocess.run([*CLI, "compare", scenario, "--duration", "0.2", "--no-record", "--out", "o",
                                "--no-progress"], cwd=where, env=env, capture_output=True, text=True)
            assert p.returncode == 0, (order, where, p.stderr)
