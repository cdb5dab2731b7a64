"""docs/contest.md's ``tune paper --variant pd`` example (``tune-pd``): 30 trials, resumed to 40, on one
worker (so the trials come one after another and the study is the same on every run), then the default and
the tuned PD on seed 7.

The study's trials are known only once it has run, so the experiment ``produce``\\ s its rows: it runs the
study with :func:`pantilt_mj.sweep.tune.tune` in a temporary folder, stores one row per complete trial (a
``contest.tune_trial`` job: the trial's score at its parameters, which verify reruns alone), then runs the
two seed-7 ``run`` jobs at the best feasible parameters. Its definition is the study's settings.
"""

from __future__ import annotations

import tempfile
from collections.abc import Callable
from pathlib import Path

from ..base import Experiment, Job, Results, Row, evaluator, job
from ..jobs import job_inputs, run_job, scenario_table

NAME = "tune-pd"
#: the tuning set (``pantilt-mj tune paper --variant pd``: one seed, the nominal plant, the scenario's length)
TUNING_SET = {"scenario": "paper.toml", "variant": "pd", "seeds": 1, "plant_perturbation": 0.0, "duration": None}
#: the study: its complete trials after the first run and after the resume; the sampler and its seed
STUDY = {"trials": [30, 40], "sampler": "tpe", "seed": 0, "workers": 1}
SEED = 7  # the seed the default and the tuned PD are compared on
ADDED = {"controller": {"kind": "pd"}}  # the variant ``tune --variant pd`` adds to paper.toml


def _tuning_set(a: dict):  # noqa: ANN202 - sweep.tune.TuneSet
    from ...sweep.tune import TuneSet

    _t, sc = scenario_table(a["scenario"], {f"variants.{a['variant']}": ADDED})
    return TuneSet([sc], a["variant"], a["seeds"], a["plant_perturbation"], a["duration"])


@evaluator("contest.tune_trial")
def _trial(a: dict) -> dict:
    """One trial's score (:func:`pantilt_mj.sweep.tune.score`): its runs at ``params`` on the tuning set, against
    the study's torque and chatter budgets (N·m per axis)."""
    from ...sweep.tune import score

    return score(_tuning_set(a), a["params"], a["torque_budget"], a["chatter_budget"])


def _study(settings: dict) -> list[Row]:
    """Run the study (its settings: :data:`TUNING_SET` and :data:`STUDY`) in a temporary folder: one
    ``contest.tune_trial`` row per complete trial (its args carry the study's budgets), out as the study scored
    it, cost the trial's wall time."""
    import optuna
    from optuna.trial import TrialState

    from ...sweep.tune import STUDY_FILE, STUDY_NAME, tune

    tset = _tuning_set(settings)
    with tempfile.TemporaryDirectory(prefix="pantilt-tune-pd-") as tmp:
        for i, n in enumerate(settings["trials"]):
            tune(tset, Path(tmp), n, workers=settings["workers"], resume=i > 0, sampler=settings["sampler"],
                 seed=settings["seed"], progress=False)
        study = optuna.load_study(study_name=STUDY_NAME, storage=f"sqlite:///{Path(tmp) / STUDY_FILE}")
        budgets = {k: study.user_attrs[k] for k in ("torque_budget", "chatter_budget")}
        trials = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
        rows = [{**job(f"trial{t.number:02d}", "contest.tune_trial", **TUNING_SET, params=dict(t.params), **budgets),
                 "out": dict(t.user_attrs), "cost_s": round(t.duration.total_seconds(), 3)} for t in trials]
    return rows


def _best(rows: list[Row]) -> Row:
    """The best feasible trial (lowest objective, then lowest number), as ``tune`` picks it."""
    feasible = [r for r in rows if r["kind"] == "contest.tune_trial" and r["out"]["feasible"]]
    return min(feasible, key=lambda r: (r["out"]["objective"], r["id"]))


def _runs(best_values: dict | None) -> list[Job]:
    """paper.toml at seed 7: the default PD, and (given the tuned ``[controller]`` values) the tuned one."""
    out = [run_job(f"seed{SEED}/pd", TUNING_SET["scenario"], "pd", seed=SEED, overrides={"variants.pd": ADDED})]
    if best_values is not None:
        tuned = {"controller": {**ADDED["controller"], **best_values}}
        out.append(run_job(f"seed{SEED}/pd_tuned", TUNING_SET["scenario"], "pd_tuned", seed=SEED,
                           overrides={"variants.pd": ADDED, "variants.pd_tuned": tuned}))
    return out


def _jobs() -> list[Job]:
    """The definition: the study's settings (an entry no executor runs: :func:`_produce` runs the study and
    stores its trials instead) and the default PD's run."""
    return [job("study", "contest.tune_study", **TUNING_SET, **STUDY), *_runs(None)]


def _produce(execute: Callable[[list[Job]], list[Row]]) -> list[Row]:
    """The study's trials (run here: a study starts its own one-worker cluster), then the seed-7 runs."""
    from ...sweep.tune import trial_values

    rows = _study({**TUNING_SET, **STUDY})
    best = _best(rows)
    return rows + execute(_runs(trial_values(_tuning_set(TUNING_SET), best["args"]["params"])))


def _render(res: Results) -> dict[str, str]:
    """The study (trials, feasible share, torque budget N·m, best mean RMS e deg and gains), then the default
    and the tuned PD on seed 7 (RMS e deg, RMS τ and chatter τ N·m, pan / tilt)."""
    rows = res.rows(NAME)
    trials = [r for r in rows if r["kind"] == "contest.tune_trial"]
    best = _best(trials)
    p, budget = best["args"]["params"], best["args"]["torque_budget"]
    feasible = sum(bool(r["out"]["feasible"]) for r in trials) / len(trials)
    lines = [f"| study | {len(trials)} trials, {100 * feasible:.1f} % feasible; budget RMS τ ≤ {budget[0]:.2f} / "
             f"{budget[1]:.2f} N·m; best mean RMS e {best['out']['objective']:.4f}° at Kp {p['Kp.pan']:.0f}, "
             f"{p['Kp.tilt']:.0f}; Kd {p['Kd.pan']:.1f}, {p['Kd.tilt']:.1f} |", "|---|---|"]
    out = res.by_id(NAME)
    for v, what in (("pd", "default PD, seed 7"), ("pd_tuned", "tuned PD, seed 7")):
        r = out[f"seed{SEED}/{v}"]
        lines.append(f"| {what} | RMS e {r['pan_rms_e_deg']:.3f}° / {r['tilt_rms_e_deg']:.3f}°, RMS τ "
                     f"{r['pan_rms_tau']:.2f} / {r['tilt_rms_tau']:.2f} N·m, chatter τ {r['pan_chatter_tau']:.2f} / "
                     f"{r['tilt_chatter_tau']:.2f} N·m (pan / tilt) |")
    return {NAME: "\n".join(lines)}


EXPERIMENTS = [
    Experiment(NAME, "tune paper --variant pd on one worker: 30 trials, resumed to 40; the default and the tuned "
               "PD on seed 7", (NAME,), _jobs, _render, inputs=lambda: job_inputs(_jobs()), produce=_produce,
               stratum=lambda j: j["kind"]),  # the trials, then the runs
]
