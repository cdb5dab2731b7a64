"""``pantilt-mj tune`` as a store under the writer's discipline: each attack of the issues "Safe under attack, second
pass" and "Users' second pass" is a test named after it. Each asserts one line on stderr, the exit code, and that
nothing outside --out was touched or read (a victim file's bytes and mtime unchanged)."""

from __future__ import annotations

import json
import os
import shutil
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pantilt_mj.cli.app import main
from pantilt_mj.sweep.tunestore import NAMES

ROOT = Path(__file__).resolve().parent.parent
PAPER = str(ROOT / "scenarios" / "paper.toml")
FAST = ["--duration", "0.3", "--workers", "1", "--torque-budget", "100,100", "--chatter-budget", "100,100",
        "--no-progress"]


def tune(argv: list[str], capsys: pytest.CaptureFixture) -> tuple[int, str, str]:
    """``pantilt-mj tune ARGV`` in this process: (exit code, stdout, stderr)."""
    capsys.readouterr()
    rc = main(["tune", *argv])
    got = capsys.readouterr()
    return rc, got.out, got.err


def one_line(err: str) -> str:
    assert err.count("\n") == 1 and err.startswith(("error: ", "interrupted")), err
    return err


class Victim:
    """A file outside --out: its bytes and mtime must not change (nothing written or read through a link)."""

    def __init__(self, path: Path, data: bytes = b"the victim's bytes\n") -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)
        os.utime(path, ns=(1_000_000_000, 1_000_000_000))  # atime too: a read through a link would not show
        self.path = path
        self.data = data

    def untouched(self) -> bool:
        st = os.stat(self.path)
        return self.path.read_bytes() == self.data and st.st_mtime_ns == 1_000_000_000


@pytest.fixture(scope="module")
def study(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real tiny study (2 trials) of a scenario copied beside it: DIR/scenario.toml, DIR/out/."""
    top = tmp_path_factory.mktemp("study")
    shutil.copy(PAPER, top / "scenario.toml")
    assert main(["tune", str(top / "scenario.toml"), "--variant", "pd", "--trials", "2", *FAST,
                 "--out", str(top / "out")]) == 0
    return top


def copy_study(study: Path, to: Path) -> tuple[Path, Path]:
    """The fixture's scenario and study copied to ``to`` (the study's manifest still names the fixture's
    scenario path, so a copy resumes only with it)."""
    shutil.copytree(study / "out", to)
    return study / "scenario.toml", to


# -- 1. no escapes ----------------------------------------------------------------------------------------------


@pytest.mark.slow
def test_the_names_tune_writes_are_the_ones_guarded(study: Path) -> None:
    """Every name a real tune left under --out is one the folder check guards."""
    assert {p.name for p in (study / "out").iterdir()} <= set(NAMES)
    assert {"study.db", "tune.json", "tuned.toml", "convergence.png"} <= {p.name for p in (study / "out").iterdir()}


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("dangling", [False, True])
@pytest.mark.parametrize("resume", [False, True])
def test_a_link_planted_at_any_name_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture, name: str,
                                               dangling: bool, resume: bool) -> None:
    victim = Victim(tmp_path / "X" / "victim.db")
    out = tmp_path / "O"
    out.mkdir()
    (out / name).symlink_to(tmp_path / "X" / "new.db" if dangling else victim.path)
    rc, _, err = tune([PAPER, "--variant", "pd", "--trials", "2", *FAST, "--out", str(out),
                       *(["--resume"] if resume else [])], capsys)
    assert rc == 2 and "is a symbolic link; refused" in one_line(err), err
    assert victim.untouched() and not (tmp_path / "X" / "new.db").exists()
    assert sorted(p.name for p in out.iterdir()) == [name]


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("what", ["folder", "fifo"])
def test_a_non_file_planted_at_any_name_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture, name: str,
                                                   what: str) -> None:
    out = tmp_path / "O"
    out.mkdir()
    (out / name).mkdir() if what == "folder" else os.mkfifo(out / name)
    rc, _, err = tune([PAPER, "--variant", "pd", "--trials", "2", *FAST, "--out", str(out)], capsys)
    assert rc == 2 and f"is a {'folder' if what == 'folder' else 'FIFO'}; refused" in one_line(err), err
    assert sorted(p.name for p in out.iterdir()) == [name]


# -- 2. a refusal changes nothing and imports nothing -------------------------------------------------------------


def _marker_module(tmp_path: Path) -> tuple[Path, Path]:
    """A user's controller whose import writes a marker file: (scenario, marker)."""
    marker = tmp_path / "imported"
    (tmp_path / "marked.py").write_text(
        f"from pathlib import Path\nPath({str(marker)!r}).write_text('imported')\n"
        "from pantilt_mj.control import Tunable\n\n\nclass PD:\n    reads_acceleration = False\n"
        "    tunable = (Tunable('Kp', (1.0,), (2.0,)),)\n\n    def __init__(self, ctx):\n        pass\n")
    sc = tmp_path / "marked.toml"
    sc.write_text('[variants.m]\ncontroller = { kind = "marked:PD" }\n')
    return sc, marker


@pytest.mark.parametrize("resume", [False, True])
def test_a_refused_folder_imports_no_users_module(tmp_path: Path, capsys: pytest.CaptureFixture,
                                                  resume: bool) -> None:
    sc, marker = _marker_module(tmp_path)
    out = tmp_path / "O"
    if not resume:  # a study there without --resume; with it: no study
        out.mkdir()
        (out / "study.db").write_bytes(b"")
    rc, _, err = tune([str(sc), "--variant", "m", "--trials", "2", *FAST, "--out", str(out),
                       *(["--resume"] if resume else [])], capsys)
    assert rc == 2 and ("exists (use --resume" if not resume else "--resume: no study in") in one_line(err)
    assert not marker.exists()
    assert (out / "study.db").read_bytes() == b"" if not resume else not out.exists()


def _optuna_db(path: Path, study_name: str) -> None:
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    optuna.create_study(study_name=study_name, storage=f"sqlite:///{path}")


def _foreign_sqlite(path: Path) -> None:
    con = sqlite3.connect(path)
    con.execute("CREATE TABLE notes (body TEXT)")
    con.execute("INSERT INTO notes VALUES ('mine')")
    con.commit()
    con.close()


@pytest.mark.parametrize("kind, needle", [
    ("empty", "is an empty file"),
    ("random", "is not an SQLite database"),
    ("sqlite", "another program's SQLite database"),
    ("optuna", "an Optuna database without a study named 'tune'"),
    ("truncated", "is unreadable"),
])
def test_a_foreign_database_is_refused_untouched(tmp_path: Path, capsys: pytest.CaptureFixture, kind: str,
                                                 needle: str) -> None:
    out = tmp_path / "O"
    out.mkdir()
    db = out / "study.db"
    if kind == "empty":
        db.write_bytes(b"")
    elif kind == "random":
        db.write_bytes(os.urandom(4096))
    elif kind == "sqlite":
        _foreign_sqlite(db)
    else:
        _optuna_db(db, "someone_elses")
        if kind == "truncated":
            db.write_bytes(db.read_bytes()[: db.stat().st_size // 3])
    before = Victim(db, db.read_bytes())  # the database itself is the victim here
    rc, _, err = tune([PAPER, "--variant", "pd", "--trials", "2", *FAST, "--out", str(out), "--resume"], capsys)
    assert rc == 2 and needle in one_line(err), err
    assert before.untouched() and sorted(p.name for p in out.iterdir()) == ["study.db"]


@pytest.mark.slow
@pytest.mark.parametrize("key", ["torque_budget", "chatter_budget"])
def test_a_study_with_budgets_stored_as_strings_is_refused(study: Path, tmp_path: Path,
                                                           capsys: pytest.CaptureFixture, key: str) -> None:
    sc, out = copy_study(study, tmp_path / "O")
    con = sqlite3.connect(out / "study.db")
    con.execute("UPDATE study_user_attributes SET value_json = ? WHERE key = ?", (json.dumps(["1", "2"]), key))
    con.commit()
    con.close()
    before = Victim(out / "study.db", (out / "study.db").read_bytes())
    rc, _, err = tune([str(sc), "--variant", "pd", "--trials", "3", *FAST, "--out", str(out), "--resume"], capsys)
    assert rc == 2 and f"whose {key} is" in one_line(err), err
    assert before.untouched()


# -- 3. a lock ----------------------------------------------------------------------------------------------------


def test_a_second_tune_is_refused_naming_the_holder(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """Another process holds the study's lock (output/lock.py): this tune is refused, naming it; nothing written."""
    out = tmp_path / "O"
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time; from pathlib import Path; from pantilt_mj.output.lock import Lock\n"
         f"with Lock(Path({str(out)!r}), 'tune study'):\n    print('held', flush=True)\n    time.sleep(60)"],
        stdout=subprocess.PIPE, text=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
    try:
        assert holder.stdout.readline().strip() == "held"
        rc, _, err = tune([PAPER, "--variant", "pd", "--trials", "2", *FAST, "--out", str(out)], capsys)
        assert rc == 2 and f"the tune study is in use by pid {holder.pid}" in one_line(err), err
        assert sorted(p.name for p in out.iterdir()) == [".pantilt.lock"]
    finally:
        holder.kill()
        holder.wait()


@pytest.mark.slow
def test_two_resumes_at_once_give_the_trials_asked_for(study: Path, tmp_path: Path) -> None:
    sc, out = copy_study(study, tmp_path / "O")
    argv = [sys.executable, "-m", "pantilt_mj.cli", "tune", str(sc), "--variant", "pd", "--trials", "4", *FAST,
            "--out", str(out), "--resume"]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    procs = [subprocess.Popen(argv, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)]
    time.sleep(0.5)
    procs.append(subprocess.Popen(argv, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))
    got = [(p.wait(timeout=300), p.stderr.read()) for p in procs]
    assert sorted(rc for rc, _ in got) == [0, 2], got
    refused = next(err for rc, err in got if rc == 2)
    assert "the tune study is in use by pid" in one_line(refused)
    assert json.loads((out / "tune.json").read_text())["n_trials"] == 4


# -- 4. a manifest ------------------------------------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("edit, needle", [
    (lambda t: t.replace('name = "paper"', 'name = "renamed"'), "name was 'paper', now 'renamed'"),
    (lambda t: t + '\n[plant]\nFs = [0.5, 0.5]\n', "plant was '(none)', now {'Fs': [0.5, 0.5]}"),
    (lambda t: t + '\n[variants.pd]\ncontroller = { kind = "dob" }\n', "was controller kind 'pd', now 'dob'"),
])
def test_resume_refuses_an_edited_scenario_naming_what_changed(study: Path, tmp_path: Path,
                                                               capsys: pytest.CaptureFixture, edit, needle) -> None:
    sc, out = copy_study(study, tmp_path / "O")
    text = sc.read_text()
    before = Victim(out / "study.db", (out / "study.db").read_bytes())
    try:
        sc.write_text(edit(text))
        rc, _, err = tune([str(sc), "--variant", "pd", "--trials", "3", *FAST, "--out", str(out), "--resume"],
                          capsys)
    finally:
        sc.write_text(text)
    assert rc == 2 and "--resume: the study in" in one_line(err) and needle in err, err
    assert before.untouched()


@pytest.mark.slow
def test_resume_refuses_another_seed(study: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    sc, out = copy_study(study, tmp_path / "O")
    rc, _, err = tune([str(sc), "--variant", "pd", "--trials", "3", *FAST, "--out", str(out), "--resume",
                       "--seed", "5"], capsys)
    assert rc == 2 and "--seed: the study in" in one_line(err) and "uses seed 0, got 5" in err


# -- 5. a study created only when its first trial can run ---------------------------------------------------------


def test_a_failure_while_the_budget_is_measured_leaves_nothing(tmp_path: Path, capsys: pytest.CaptureFixture,
                                                               monkeypatch: pytest.MonkeyPatch) -> None:
    """Ctrl-C while the baseline's budget is measured (and, the same path, no baseline variant): no study.db."""
    from pantilt_mj.sweep import tune as tune_mod

    def interrupted(*a: object, **k: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(tune_mod, "_measure_budgets", interrupted)
    out = tmp_path / "O"
    rc, _, err = tune([PAPER, "--variant", "pd", "--trials", "2", "--duration", "0.3", "--workers", "1",
                       "--no-progress", "--out", str(out)], capsys)
    assert rc == 130 and "nothing was kept" in one_line(err), err
    assert not out.exists()
    rc, _, err = tune([PAPER, "--variant", "pd", "--trials", "2", *FAST, "--out", str(out), "--resume"], capsys)
    assert rc == 2 and "--resume: no study in" in one_line(err)  # not "tuned with scenarios = None"


def test_no_baseline_variant_leaves_nothing(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    sc = tmp_path / "nobase.toml"
    sc.write_text('extends = "paper"\nname = "nobase"\n')
    out = tmp_path / "O"
    # two scenarios with different baselines: the budget cannot be measured
    other = tmp_path / "other.toml"
    other.write_text('extends = "paper"\nname = "other"\n[compare]\nbaseline = "afb"\n')
    rc, _, err = tune([str(sc), str(other), "--variant", "pd", "--trials", "2", "--duration", "0.3", "--workers",
                       "1", "--no-progress", "--out", str(out)], capsys)
    assert rc == 2 and "--torque-budget: required" in one_line(err), err
    assert not out.exists()


@pytest.mark.parametrize("tunable, needle", [
    ("Tunable('Kp', (10.0,), (1.0,))", "low[0] = 10.0 > high[0] = 1.0"),
    ("Tunable('Kp', (-1.0,), (1.0,))", "low[0] = -1.0; the bounds must be finite numbers > 0"),
    ("Tunable('Kp', (float('nan'),), (1.0,))", "low[0] = nan"),
    ("Tunable('Kp', (1.0,), (float('inf'),))", "high[0] = inf"),
    ("Tunable('Kp', (1.0, 1.0), (2.0,))", "low has 2 entries, high 1"),
    ("Tunable('Kp', ('1',), ('2',))", "low[0] = '1'"),
    ("Tunable('Kp', (), ())", "empty range (tunes nothing)"),
    ("Tunable('Kp', (1.0,), (2.0,)), Tunable('Kp', (1.0,), (2.0,))", "declared twice"),
])
def test_bad_tunable_ranges_are_one_line_before_any_trial(tmp_path: Path, capsys: pytest.CaptureFixture,
                                                          tunable: str, needle: str) -> None:
    (tmp_path / "ranged.py").write_text(
        "from pantilt_mj.control import Tunable\n\n\nclass PD:\n    reads_acceleration = False\n"
        f"    tunable = ({tunable},)\n\n    def __init__(self, ctx):\n        pass\n")
    sc = tmp_path / "ranged.toml"
    sc.write_text('[variants.r]\ncontroller = { kind = "ranged:PD" }\n')
    out = tmp_path / "O"
    rc, _, err = tune([str(sc), "--variant", "r", "--trials", "2", *FAST, "--out", str(out)], capsys)
    assert rc == 2 and needle in one_line(err), err
    assert not out.exists()


@pytest.mark.slow
def test_ctrl_c_mid_trial_marks_it_failed(study: Path, tmp_path: Path, capsys: pytest.CaptureFixture,
                                          monkeypatch: pytest.MonkeyPatch) -> None:
    """Ctrl-C once a resumed study's trial has run (before it is told): that trial is FAIL, not RUNNING; exit 130."""
    import optuna
    from optuna.trial import TrialState

    from pantilt_mj.sweep import tune as tune_mod

    def interrupted(*a: object, **k: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(tune_mod, "evaluate", interrupted)
    sc, out = copy_study(study, tmp_path / "O")
    rc, _, err = tune([str(sc), "--variant", "pd", "--trials", "4", *FAST, "--out", str(out), "--resume"], capsys)
    assert rc == 130 and "the finished trials are kept in" in one_line(err), err
    states = [t.state for t in optuna.load_study(study_name="tune", storage=f"sqlite:///{out / 'study.db'}").trials]
    assert states == [TrialState.COMPLETE] * 2 + [TrialState.FAIL], states


@pytest.mark.slow
def test_ctrl_c_in_a_new_studys_first_trial_leaves_nothing(tmp_path: Path, capsys: pytest.CaptureFixture,
                                                           monkeypatch: pytest.MonkeyPatch) -> None:
    from pantilt_mj.sweep import tune as tune_mod

    def interrupted(*a: object, **k: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(tune_mod, "evaluate", interrupted)
    out = tmp_path / "O"
    rc, _, err = tune([PAPER, "--variant", "pd", "--trials", "2", *FAST, "--out", str(out)], capsys)
    assert rc == 130 and "nothing was kept" in one_line(err), err
    assert not out.exists()


# -- 6. tuner mistakes said plainly -------------------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("cls, needle", [
    ("Raises", "RuntimeError: boom in the user's step"),  # a controller raising
    ("Strict", "unknown params ['Kpp']"),  # a misspelt tunable the controller rejects
])
def test_every_trial_failing_is_exit_2_with_the_first_reason(tmp_path: Path, capsys: pytest.CaptureFixture,
                                                             cls: str, needle: str) -> None:
    (tmp_path / "bad.py").write_text(
        "import numpy as np\nfrom pantilt_mj.control import Tunable\n\n\n"
        "class Raises:\n    reads_acceleration = False\n    tunable = (Tunable('Kp', (1.0, 1.0), (10.0, 10.0)),)\n\n"
        "    def __init__(self, ctx):\n        pass\n\n    def reset(self):\n        pass\n\n"
        "    def step(self, k, est, des):\n        raise RuntimeError(\"boom in the user's step\")\n\n\n"
        "class Strict:\n    reads_acceleration = False\n    tunable = (Tunable('Kpp', (1.0, 1.0), (10.0, 10.0)),)\n\n"
        "    def __init__(self, ctx):\n        unknown = set(ctx.params) - {'Kp'}\n        if unknown:\n"
        "            raise ValueError(f'unknown params {sorted(unknown)}')\n        self.tau = np.zeros(ctx.n)\n\n"
        "    def reset(self):\n        pass\n\n    def step(self, k, est, des):\n        return self.tau\n")
    sc = tmp_path / "bad.toml"
    sc.write_text(f'[variants.v]\ncontroller = {{ kind = "bad:{cls}" }}\n')
    out = tmp_path / "O"
    rc, _, err = tune([str(sc), "--variant", "v", "--trials", "2", *FAST, "--out", str(out)], capsys)
    assert rc == 2 and "every trial failed (2); trial 0: failed:" in one_line(err) and needle in err, err
    assert not out.exists()  # nothing behind: the retry after the fix is a new tune


def test_a_bug_in_a_trial_is_a_bug_not_an_infeasible_trial(monkeypatch: pytest.MonkeyPatch) -> None:
    """A trial's run refused (a UserError) is a failed row; any other exception (a bug in the package) propagates
    from the trial's task, so the tune stops with exit 4 instead of scoring it infeasible."""
    from pantilt_mj.scenario.schema import load_scenario
    from pantilt_mj.sweep import tune as tune_mod

    tset = tune_mod.TuneSet([load_scenario(Path(PAPER))], "no_afb", duration=0.01)
    task = {"variant": "no_afb", "values": {"Kp": "not a gain"}, "runs": tset.runs(), "duration": 0.01}
    assert tune_mod.run_trial(task)["rows"][0]["status"] == "failed"  # the user's value: infeasible
    monkeypatch.setattr(tune_mod, "metric_row", lambda m: 1 / 0)
    with pytest.raises(ZeroDivisionError):
        tune_mod.run_trial({**task, "values": {}})


# -- 7. bad --out and --seed --------------------------------------------------------------------------------------


@pytest.mark.parametrize("where, needle", [
    ("/proc/pantilt-x", "cannot create"),
    ("/sys/pantilt-x", "cannot create"),
    ("FILE/sub", "Not a directory"),
    ("L" * 300, "File name too long"),
])
def test_an_out_that_cannot_be_a_study_folder_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture,
                                                          where: str, needle: str) -> None:
    (tmp_path / "FILE").write_text("a file\n")
    out = where if where.startswith("/") else str(tmp_path / where)
    rc, _, err = tune([PAPER, "--variant", "pd", "--trials", "2", *FAST, "--out", out], capsys)
    assert rc == 2 and needle in one_line(err), err
    assert (tmp_path / "FILE").read_text() == "a file\n"


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes anywhere")
def test_a_read_only_out_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    ro = tmp_path / "ro"
    ro.mkdir(mode=0o555)
    rc, _, err = tune([PAPER, "--variant", "pd", "--trials", "2", *FAST, "--out", str(ro)], capsys)
    assert rc == 2 and "not writable" in one_line(err), err


def test_a_seed_beyond_the_samplers_range_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    rc, _, err = tune([PAPER, "--variant", "pd", "--seed", "18446744073709551616", *FAST, "--out",
                       str(tmp_path / "O")], capsys)
    assert rc == 2 and "--seed: must be an integer from 0 to 4294967295" in one_line(err), err


# -- 8. a short summary -------------------------------------------------------------------------------------------


@pytest.mark.slow
def test_tune_ends_with_a_three_line_summary(study: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    sc, out = copy_study(study, tmp_path / "O")
    rc, stdout, err = tune([str(sc), "--variant", "pd", "--trials", "3", *FAST, "--out", str(out), "--resume"],
                           capsys)
    assert rc == 0, err
    lines = stdout.splitlines()
    assert len(lines) == 3 and lines[0].startswith("best: ") and "Kp.pan=" in lines[0], stdout
    assert lines[1] == "trials: 3 complete (3 feasible, 0 infeasible), 0 pruned, 0 failed"
    assert lines[2].startswith(f"wrote {out}/: tune.json")
    rc, stdout, err = tune([str(sc), "--variant", "pd", "--trials", "3", *FAST, "--out", str(out), "--resume",
                            "--json"], capsys)
    assert rc == 0 and json.loads(stdout[: stdout.rindex("}") + 1]) == json.loads((out / "tune.json").read_text())
