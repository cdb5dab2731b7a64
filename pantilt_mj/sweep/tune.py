"""``pantilt-mj tune``: one variant's controller gains tuned on Optuna, its trials on the sweep engine's Dask cluster.

The study lives in ``DIR/study.db`` (SQLite, Optuna's own storage: ``optuna.load_study(study_name="tune",
storage="sqlite:///DIR/study.db")`` reads it), so a tune resumes and can be inspected with Optuna's tools.

* **Search space**: the keys the variant's kind declares (:data:`pantilt_mj.control.base.KINDS`, ``tunable``;
  a user's controller its class's ``tunable``), each entry log-uniform in its range. Trial 0 is the kind's
  default (the centre of every range), so the tuned gains are never worse than the default on the tuning set.
* **Tuning set**: the scenarios given, each at ``seeds`` seeds (its ``simulation.seed`` + 0, 1, …), each seed's
  plant drawn within ± ``plant_perturbation`` of the scenario's plant (the sweep's draw,
  :func:`pantilt_mj.sweep.spec.perturbed_plant`); the controller's model stays the nominal one.
* **Objective**: the mean RMS e (deg) over both axes and every run of the set (minimised).
* **Constraints**: per axis, the mean RMS τ over the set ≤ the torque budget (default: the scenarios'
  ``compare.baseline`` variant on the same set × 1.05) and the mean ``chatter_tau`` ≤ the chatter budget
  (default: :data:`CHATTER_FRACTION` × the torque budget); a run that does not complete (diverged: a torque
  command beyond 100 × the limit, |q| beyond a turn, a non-finite value) makes the trial infeasible, with the
  objective :data:`FAILED_DEG`. TPE takes the constraints as Optuna constraints; CMA-ES (which has none) is told
  the objective plus :data:`FAILED_DEG` for an infeasible trial.
* **Parallel**: one trial's runs are one task on the cluster; as many trials are in flight as it has threads.
  Ctrl-C: the finished trials are in the study; the ones in flight are marked failed and not counted.
"""

from __future__ import annotations

import copy
import math
import os
import sys
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import tomli_w

from ..control.base import Tunable, tunables
from ..errors import UserError
from ..output.files import Outputs, create_exclusive
from ..output.lock import Lock
from ..plant.model import JOINTS
from ..scenario.schema import Scenario, scenario_from_dict
from . import SCHEDULER_TIMEOUT_S
from .engine import _Cluster, _one_line, _progress, metric_row
from .gate import run_gated
from .spec import perturbed_plant
from .store import changed_module, git_commit, package_sha256
from .tunestore import STUDY_FILE, check_folder, check_space, manifest, manifest_change, read_study

__all__ = ["TuneSet", "tune", "trial_counts", "run_trial", "evaluate", "search_space", "trial_values", "score",
           "STUDY_FILE", "STUDY_NAME", "SAMPLERS", "FAILED_DEG", "CHATTER_FRACTION", "TORQUE_MARGIN", "CONSTRAINTS"]

STUDY_NAME = "tune"
SAMPLERS = ("tpe", "cmaes")
FAILED_DEG = 90.0  # deg: the objective of a trial with a run that did not complete (and CMA-ES's penalty)
TORQUE_MARGIN = 1.05  # the default torque budget: the baseline variant's RMS τ × this
CHATTER_FRACTION = 0.25  # the default chatter budget: this × the torque budget, per axis (N·m above 3 Hz)
CONSTRAINTS = tuple(f"{m}_{ax}" for m in ("rms_tau", "chatter_tau") for ax in JOINTS)


@dataclass
class TuneSet:
    """What a tune is scored on: the scenarios, the variant tuned, seeds per scenario, the plant's spread and the
    run length (s; None: each scenario's own)."""

    scenarios: list[Scenario]
    variant: str
    seeds: int = 1
    plant_perturbation: float = 0.0
    duration: float | None = None

    def runs(self) -> list[dict]:
        """One entry per run: the scenario's TOML table (merged over what it extends; the seed's drawn plant
        applied), its path, text, seed."""
        out = []
        for sc in self.scenarios:
            raw = sc.raw
            for i in range(self.seeds):
                seed = sc.simulation.seed + i
                table = copy.deepcopy(raw)
                if self.plant_perturbation > 0:
                    table.setdefault("plant", {}).update(perturbed_plant(sc, seed, self.plant_perturbation))
                out.append({"scenario": table, "path": str(sc.path), "text": sc.text, "seed": seed})
        return out

    def user_modules(self) -> dict[str, str]:
        """{resolved path: sha256} of the user code the variant's controller loads in each scenario, located
        and hashed without importing it (:func:`pantilt_mj.control.user.user_controller_unimported`)."""
        from ..runner import build_loop

        code: dict[str, str] = {}
        for sc in self.scenarios:
            loop = build_loop(sc, self.variant, duration=2.0 / sc.simulation.control_rate, user_code=False)
            code.update(getattr(loop.law, "sources", {}))
        return code

    def describe(self) -> dict[str, object]:
        """The set as the study stores it (a resume must tune on the same set)."""
        return {"scenarios": [str(sc.path) for sc in self.scenarios], "variant": self.variant, "seeds": self.seeds,
                "plant_perturbation": self.plant_perturbation, "duration": self.duration}


def _set(table: dict, variant: str, key: str, value: object) -> None:
    """``variants.V.controller.KEY`` (or ``…controller.params.NAME`` for ``params.NAME``) = value."""
    cc = table.setdefault("variants", {}).setdefault(variant, {}).setdefault("controller", {})
    if key.startswith("params."):
        cc = cc.setdefault("params", {})
        key = key.removeprefix("params.")
    cc[key] = value


def _values(space: tuple[Tunable, ...], params: dict[str, float]) -> dict[str, object]:
    """A trial's parameters as ``[controller]`` values: a per-joint key a list, a scalar key a number."""
    out: dict[str, object] = {}
    for t in space:
        v = [float(params[n]) for n in t.names()]
        out[t.key] = v[0] if len(v) == 1 else v
    return out


def search_space(tset: TuneSet) -> tuple[Tunable, ...]:
    """The keys the tuned variant's kind declares tunable (a user's controller: its class's), with their ranges."""
    sc0 = tset.scenarios[0]
    return tunables(sc0.controller_for(tset.variant).kind, sc0.path.parent.resolve() if sc0.path else None)


def trial_values(tset: TuneSet, params: dict[str, float]) -> dict[str, object]:
    """A trial's parameters (Optuna's names, e.g. ``Kp.pan``) as the tuned variant's ``[controller]`` values."""
    return _values(search_space(tset), params)


def score(tset: TuneSet, params: dict[str, float], torque_budget: list[float],
          chatter_budget: list[float]) -> dict[str, object]:
    """The score :func:`tune` gives a trial with ``params``, its runs in this process (:func:`evaluate`'s dict;
    budgets per axis, N·m)."""
    task = {"variant": tset.variant, "values": trial_values(tset, params), "runs": tset.runs(),
            "duration": tset.duration}
    return evaluate(run_trial(task)["rows"], torque_budget, chatter_budget)


def run_trial(task: dict) -> dict:
    """Run one trial's runs in this process (a Dask task): ``{"rows": [metric_row, …]}``, a failed row per
    run that raised. ``task``: variant, values (key → value), runs (:meth:`TuneSet.runs`), duration."""
    rows = []
    for run in task["runs"]:
        table = copy.deepcopy(run["scenario"])
        for k, v in task["values"].items():
            _set(table, task["variant"], k, v)
        try:
            sc = scenario_from_dict(table, Path(run["path"]), run["text"])
            vr = run_gated(sc, task["variant"], run["seed"], task["duration"])
            rows.append(metric_row(vr.metrics))
        except UserError as exc:  # a run refused (a value, a user's controller): the trial is infeasible
            rows.append({"status": "failed", "reason": _one_line(exc)})
        # any other exception is a bug in the package: it propagates (the tune stops, exit 4)
    return {"rows": rows}


def _axis_mean(rows: list[dict], name: str) -> list[float]:
    return [float(np.mean([r[f"{ax}_{name}"] for r in rows])) for ax in JOINTS]


def evaluate(rows: list[dict], torque_budget: list[float], chatter_budget: list[float]) -> dict[str, object]:
    """A trial's score: ``objective`` (deg), ``constraints`` (:data:`CONSTRAINTS` → value, feasible where ≤ 0:
    the mean RMS τ and chatter minus their budgets, per axis, N·m), ``feasible``, and the means it came from."""
    ok = all(r["status"] == "completed" and r.get("pan_rms_e_deg") is not None for r in rows)
    if not ok:
        bad = next(r for r in rows if r["status"] != "completed" or r.get("pan_rms_e_deg") is None)
        return {"objective": FAILED_DEG, "constraints": dict.fromkeys(CONSTRAINTS, 1.0), "feasible": False,
                "reason": f"{bad['status']}: {bad.get('reason', '')}"}
    e = _axis_mean(rows, "rms_e_deg")
    tau, chat = _axis_mean(rows, "rms_tau"), _axis_mean(rows, "chatter_tau")
    over = [t - b for t, b in zip(tau, torque_budget)] + [c - b for c, b in zip(chat, chatter_budget)]
    return {"objective": float(np.mean(e)), "constraints": dict(zip(CONSTRAINTS, over)),
            "feasible": all(c <= 0 for c in over), "rms_e_deg": e, "rms_tau": tau, "chatter_tau": chat}


def _sampler(name: str, seed: int):  # noqa: ANN202 - an optuna sampler
    import optuna

    if name == "cmaes":
        return optuna.samplers.CmaEsSampler(seed=seed, warn_independent_sampling=False)
    return optuna.samplers.TPESampler(seed=seed)  # it reads the constraints each trial sets (Trial.set_constraint)


def _check_study_file(out: Path, resume: bool) -> Path:
    """``out``'s study file, refused when it is there without --resume or missing with it (and ``out`` when it
    cannot hold a study: :func:`pantilt_mj.sweep.tunestore.check_folder`)."""
    check_folder(out, resume)
    return out / STUDY_FILE


def _resume_checks(out: Path, attrs: dict, tset: TuneSet, sampler: str, seed: int | None,
                   torque: list[float] | None, chatter: list[float] | None) -> tuple[int, list[float], list[float]]:
    """A resumed study's seed and budgets, after refusing (one line) a tune that differs from what the study began
    with (its manifest; a study of an earlier version without one: its tuning set)."""
    stored_set = attrs.get("tuning_set")
    if stored_set != tset.describe():
        diff = next(k for k in tset.describe() if stored_set.get(k) != tset.describe()[k])
        raise UserError(f"--resume: the study in {out} was tuned with {diff} = {stored_set.get(diff)!r}, "
                        f"not {tset.describe()[diff]!r}")
    if attrs.get("sampler") != sampler:
        raise UserError(f"--sampler: the study in {out} uses {attrs.get('sampler')!r}")
    have = attrs["torque_budget"], attrs["chatter_budget"]
    for flag, given, was in (("--torque-budget", torque, have[0]), ("--chatter-budget", chatter, have[1])):
        if given is not None and not np.allclose(given, was):
            raise UserError(f"{flag}: the study's budget is {was}, got {given}")
    stored = attrs.get("manifest")
    if isinstance(stored, dict):
        if seed is not None and stored.get("seed") != seed:
            raise UserError(f"--seed: the study in {out} uses seed {stored.get('seed')!r}, got {seed}")
        seed = stored.get("seed") if isinstance(stored.get("seed"), int) else 0
        change = manifest_change(stored, manifest(tset, sampler, seed, *have))
        if change:
            raise UserError(f"--resume: the study in {out} began otherwise: {change} (tune into another --out)")
    return (0 if seed is None else seed), list(have[0]), list(have[1])


def _measure_budgets(cl, tset: TuneSet, torque: list[float] | None,  # noqa: ANN001 - _Cluster
                     chatter: list[float] | None) -> tuple[list[float], list[float]]:
    """A new study's budgets (N·m per axis): given, or measured on the baseline variant (module docstring)."""
    if torque is None:
        base = {sc.compare.baseline for sc in tset.scenarios}
        for sc in tset.scenarios:
            if sc.compare.baseline not in sc.variants:
                raise UserError(f"--torque-budget: required, {sc.path} has no variant {sc.compare.baseline!r} "
                                "(compare.baseline) to measure the budget on")
        if len(base) > 1:
            raise UserError(f"--torque-budget: required, the scenarios' compare.baseline differ ({sorted(base)})")
        rows = cl.client.submit(run_trial, {"variant": base.pop(), "values": {}, "runs": tset.runs(),
                                            "duration": tset.duration}, pure=False).result()["rows"]
        if any(r["status"] != "completed" for r in rows):
            raise UserError("--torque-budget: required, the baseline variant does not complete on the tuning set")
        torque = [TORQUE_MARGIN * x for x in _axis_mean(rows, "rms_tau")]
    if chatter is None:
        chatter = [CHATTER_FRACTION * x for x in torque]
    return list(torque), list(chatter)


def _create_study(db: Path, sampler: str, seed: int):  # noqa: ANN202 - optuna.Study
    """A new study in ``db`` (created empty by the caller: SQLite takes an empty file for an empty database)."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna.create_study(study_name=STUDY_NAME, storage=f"sqlite:///{db}", load_if_exists=False,
                               sampler=_sampler(sampler, seed), direction="minimize")


def _load_study(db: Path, sampler: str, seed: int):  # noqa: ANN202 - optuna.Study
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna.load_study(study_name=STUDY_NAME, storage=f"sqlite:///{db}", sampler=_sampler(sampler, seed))


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _complete(study) -> list:  # noqa: ANN001, ANN202 - optuna.Study, FrozenTrials
    from optuna.trial import TrialState

    return study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))


def _failed_runs(t) -> bool:  # noqa: ANN001 - a FrozenTrial
    """Whether a trial's runs were refused (a user's mistake: a key the controller rejects, a controller that
    raised), rather than run (to completion, over budget, or diverged)."""
    return str(t.user_attrs.get("reason", "")).startswith("failed:")


def tune(tset: TuneSet, out: Path, trials: int, workers: int | None = None, scheduler: str | None = None,
         resume: bool = False, sampler: str = "tpe", seed: int | None = 0, torque_budget: list[float] | None = None,
         chatter_budget: list[float] | None = None, progress: bool = True,
         scheduler_timeout: float = SCHEDULER_TIMEOUT_S, threads: int = 1) -> dict[str, object]:
    """Run the study in ``out`` until it has ``trials`` complete trials; write the outputs; return tune.json.
    ``scheduler_timeout``: how long (s) the ``scheduler`` may take to answer; ``threads``: trials at once in
    each LocalCluster worker process (as many trials are in flight as the cluster has threads); ``seed``: the
    sampler's (None: the resumed study's, a new study's 0).

    Before any work the folder is checked, locked and (``resume``) its study recognised read-only and compared
    with its manifest (:mod:`pantilt_mj.sweep.tunestore`); a new study is created once its budgets are known,
    and removed again when no trial of it completed. Every trial that fails (each run refused) with none run:
    a one-line UserError with the first one's reason. KeyboardInterrupt propagates once the trials in flight
    are marked failed (the finished ones are stored).
    """
    check_folder(out, resume)  # before anything is imported or started
    with Lock(out, "tune study"):
        check_folder(out, resume)  # again, now that no other tune can change it
        db = out / STUDY_FILE
        attrs = read_study(db, STUDY_NAME) if resume else {}
        if resume:
            seed, budget, chatter = _resume_checks(out, attrs, tset, sampler, seed, torque_budget, chatter_budget)
            moved = changed_module(attrs.get("user_modules", {}), tset.user_modules())
            if moved:
                raise UserError(f"--resume: the controller module {moved} since the study in {out} began (its "
                                "trials ran the other version; tune into another --out)")
        return _tune(tset, out, trials, workers, scheduler, resume, sampler, 0 if seed is None else seed,
                     None if not resume else (budget, chatter), torque_budget, chatter_budget, progress,
                     scheduler_timeout, threads)


def _tune(tset: TuneSet, out: Path, trials: int, workers: int | None, scheduler: str | None, resume: bool,
          sampler: str, seed: int, stored: tuple[list[float], list[float]] | None, torque_budget: list[float] | None,
          chatter_budget: list[float] | None, progress: bool, scheduler_timeout: float,
          threads: int) -> dict[str, object]:
    """:func:`tune` with the folder checked and locked (``stored``: a resumed study's budgets)."""
    import optuna
    from distributed import as_completed

    sc0 = tset.scenarios[0]
    space = search_space(tset)
    check_space(space, sc0.controller_for(tset.variant).kind)
    dists = {n: optuna.distributions.FloatDistribution(lo, hi, log=True)
             for t in space for n, lo, hi in zip(t.names(), t.low, t.high)}
    code = tset.user_modules()
    runs = tset.runs()
    db = out / STUDY_FILE
    cl = _Cluster(workers, scheduler, timeout=scheduler_timeout, threads=threads)  # unreachable: no study made yet
    study, created = None, False
    in_flight: dict[str, object] = {}
    try:
        if resume:
            budget, chatter = stored
            study = _load_study(db, sampler, seed)
        else:
            budget, chatter = _measure_budgets(cl, tset, torque_budget, chatter_budget)
            os.close(create_exclusive(db, 0o644 & ~_umask()))  # never through a link, never over a file
            created = True
            study = _create_study(db, sampler, seed)
            study.set_user_attr("torque_budget", list(budget))
            study.set_user_attr("chatter_budget", list(chatter))
            study.set_user_attr("tuning_set", tset.describe())
            study.set_user_attr("sampler", sampler)
            study.set_user_attr("user_modules", code)  # the code the trials run (sweeps' manifests do the same)
            study.set_user_attr("git_commit", git_commit())
            study.set_user_attr("package_sha256", package_sha256())
            study.set_user_attr("manifest", manifest(tset, sampler, seed, budget, chatter))
            study.enqueue_trial({n: math.sqrt(d.low * d.high) for n, d in dists.items()})  # the kind's default
        todo = trials - len(_complete(study))
        bar = _progress(trials, trials - max(todo, 0), progress and sys.stderr.isatty())
        ac = as_completed()

        def submit() -> None:
            trial = study.ask(dists)
            task = {"variant": tset.variant, "values": _values(space, trial.params), "runs": runs,
                    "duration": tset.duration}
            fut = cl.client.submit(run_trial, task, key=f"tune-{trial.number}-{time.time_ns()}", pure=False)
            in_flight[fut.key] = trial
            ac.add(fut)

        try:
            for _ in range(min(todo, cl.threads())):
                submit()
            asked = len(in_flight)
            for fut in ac:
                trial = in_flight[fut.key]
                try:
                    rows = fut.result()["rows"]
                except Exception as exc:  # a bug in a trial's runs: the trial failed, the tune stops (exit 4)
                    trial.set_user_attr("bug", _one_line(exc))
                    raise
                score = evaluate(rows, budget, chatter)
                for k, v in score.items():
                    trial.set_user_attr(k, v)
                for k, v in score["constraints"].items():
                    trial.set_constraint(k, v)
                penalty = 0.0 if score["feasible"] or sampler == "tpe" else FAILED_DEG
                study.tell(trial, score["objective"] + penalty)
                del in_flight[fut.key]
                if bar is not None:
                    bar.update(1)
                if asked < todo:
                    submit()
                    asked += 1
        finally:
            if bar is not None:
                bar.close()
    except BaseException:
        _fail(study, in_flight)
        if created:
            _discard_if_empty(study, db)
        raise
    finally:
        try:
            cl.close()
        except Exception:  # noqa: BLE001 - shutting down after Ctrl-C; the trials are stored
            pass
    done = _complete(study)
    if done and all(_failed_runs(t) for t in done):
        first = min(done, key=lambda t: t.number)
        if not resume:
            _discard_if_empty(study, db, force=True)
        raise UserError(f"every trial failed ({len(done)}{'; the study is kept' if resume else ''}); trial "
                        f"{first.number}: {_short(first.user_attrs.get('reason', '?'))}")
    return write_outputs(study, out, tset, space)


def _short(text: str, n: int = 300) -> str:
    text = " ".join(str(text).split())
    return text if len(text) <= n else text[: n - 3] + "..."


def _fail(study, in_flight: dict) -> None:  # noqa: ANN001 - optuna.Study
    """Mark the trials asked but not told (Ctrl-C, a bug) failed: none stays RUNNING."""
    from optuna.trial import TrialState

    for trial in list(in_flight.values()):
        try:
            study.tell(trial, state=TrialState.FAIL)
        except Exception:  # noqa: BLE001 - already told (the error came after its tell)
            pass
    in_flight.clear()


def _discard_if_empty(study, db: Path, force: bool = False) -> None:  # noqa: ANN001 - optuna.Study or None
    """Remove a study this tune created when no trial of it completed (``force``: whatever it holds)."""
    if study is not None and not force and _complete(study):
        return
    if study is not None:
        try:
            storage = study._storage  # noqa: SLF001 - close SQLite before its file goes
            getattr(storage, "_backend", storage).engine.dispose()
        except Exception:  # noqa: BLE001 - another storage
            pass
    for name in (db, db.with_name(db.name + "-journal")):
        try:
            name.unlink()
        except FileNotFoundError:
            pass


def _best(study):  # noqa: ANN001, ANN202 - optuna.Study → FrozenTrial or None
    feasible = [t for t in _complete(study) if t.user_attrs.get("feasible")]
    return min(feasible, key=lambda t: (t.user_attrs["objective"], t.number), default=None)


def write_outputs(study, out: Path, tset: TuneSet, space: tuple[Tunable, ...]) -> dict[str, object]:  # noqa: ANN001
    """DIR/tune.json, DIR/tuned.toml (the best feasible trial as variant ``<V>_tuned``) and DIR/convergence.png."""
    done = _complete(study)
    best = _best(study)
    summary = {
        "best_value": None if best is None else best.user_attrs["objective"],
        "best_params": None if best is None else dict(best.params),
        "n_trials": len(done),
        "feasible_fraction": sum(bool(t.user_attrs.get("feasible")) for t in done) / len(done) if done else 0.0,
        "torque_budget": study.user_attrs["torque_budget"],
        # the code the trials ran: users' controller modules {path: sha256}, and the package's identity
        "user_modules": study.user_attrs.get("user_modules", {}),
        "git_commit": study.user_attrs.get("git_commit", "unknown"),
        "package_sha256": study.user_attrs.get("package_sha256", ""),
    }
    with Outputs(force=True, root=out) as files:  # staged and renamed together; no link under out followed
        if best is not None:
            files.write_text(out / "tuned.toml", tuned_scenario(tset, _values(space, best.params), len(done)))
        files.write_bytes(out / "convergence.png", _convergence_png(done, tset.variant))
        files.write_json(out / "tune.json", summary)
    return summary


def tuned_scenario(tset: TuneSet, values: dict[str, object], n_trials: int) -> str:
    """The first scenario with variant ``<V>_tuned`` added (the variant's table with the tuned values); paths
    made absolute so the file runs from DIR; its ``[expect]`` left out (its figures are the original's). A scenario
    that extends another is written merged: the file stands alone."""
    sc = tset.scenarios[0]
    table = copy.deepcopy(sc.raw)
    table.pop("expect", None)
    table["name"] = sc.name if sc.name.endswith("_tuned") else f"{sc.name}_tuned"  # a chain of tunes keeps one name
    for section in ("plant", "nominal"):
        if sc.path is not None and "model" in table.get(section, {}):
            table[section]["model"] = str((sc.path.parent / table[section]["model"]).resolve())
    variant = copy.deepcopy(table.get("variants", {}).get(tset.variant, {}))
    variant["label"] = f"{variant.get('label') or tset.variant}, tuned ({n_trials} trials)"
    table.setdefault("variants", {})[f"{tset.variant}_tuned"] = variant
    for k, v in values.items():
        _set(table, f"{tset.variant}_tuned", k, v)
    text = (f"# {sc.name} with variant {tset.variant}_tuned: the best feasible gains of pantilt-mj tune "
            f"({n_trials} trials)\n" + tomli_w.dumps(table))
    scenario_from_dict(tomllib.loads(text), sc.path or Path("tuned.toml"), text)  # it must load as written
    return text


def _convergence_png(done: list, variant: str) -> bytes:  # noqa: ANN001 - FrozenTrials
    """Each trial's objective (feasible dots, infeasible crosses) and the best feasible so far."""
    import io

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8, 4.5), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    num = np.array([t.number for t in done])
    val = np.array([t.user_attrs["objective"] for t in done])
    ok = np.array([bool(t.user_attrs.get("feasible")) for t in done], dtype=bool)
    if len(done):
        ax.semilogy(num[ok], val[ok], "o", color="C0", ms=4, label="feasible")
        ax.semilogy(num[~ok], val[~ok], "x", color="C3", ms=5, label="infeasible (budget or diverged)")
        order = np.argsort(num)
        best = np.minimum.accumulate(np.where(ok[order], val[order], np.inf))
        ax.step(num[order], np.where(np.isfinite(best), best, np.nan), where="post", color="k", label="best feasible")
        ax.legend(loc="upper right", fontsize=8)
    ax.set(xlabel="trial", ylabel="mean RMS e over axes and runs (deg)", title=f"pantilt-mj tune: {variant}")
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    return buf.getvalue()


def trial_counts(db: Path, study_name: str = STUDY_NAME) -> dict[str, int]:
    """The study's trials by outcome: complete, feasible (of the complete), pruned, failed (Ctrl-C, a bug)."""
    import optuna
    from optuna.trial import TrialState

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    trials = optuna.load_study(study_name=study_name, storage=f"sqlite:///{db}").get_trials(deepcopy=False)
    done = [t for t in trials if t.state == TrialState.COMPLETE]
    return {"complete": len(done), "feasible": sum(bool(t.user_attrs.get("feasible")) for t in done),
            "pruned": sum(t.state == TrialState.PRUNED for t in trials),
            "failed": sum(t.state == TrialState.FAIL for t in trials)}
