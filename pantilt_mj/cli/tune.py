"""``pantilt-mj tune``: tune one variant's controller gains on Optuna (study logic: :mod:`pantilt_mj.sweep.tune`)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ..errors import UserError
from .common import (EXIT_INTERRUPTED, POSITIVE_INT, SECONDS, add_command, cluster_flags, cluster_size, flag_type,
                     float_where, int_at_least, load, progress_flag)

__all__ = ["add_parser", "run"]


def _per_axis(text: str) -> list[float]:
    """``PAN,TILT``: two positive numbers."""
    v = [float(x) for x in text.split(",")]
    if len(v) != 2 or not all(x > 0 and x < float("inf") for x in v):
        raise ValueError
    return v


PER_AXIS = flag_type(_per_axis, "two positive numbers PAN,TILT (N·m)")
MAX_SEED = 2**32 - 1  # Optuna's samplers seed numpy's RandomState: [0, 2**32)
TUNE_SEED = flag_type(int_at_least(0, MAX_SEED), f"an integer from 0 to {MAX_SEED}")
FRACTION = flag_type(float_where(lambda v: 0 <= v < 1), "a fraction in [0, 1)")


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    s = add_command(
        subparsers, "tune", "tune one variant's controller gains on Optuna (TPE or CMA-ES, trials on Dask)",
        "Tune the gains the variant's controller kind declares tunable (docs/controllers.md), "
        "log-uniform in their ranges, to minimise the mean RMS e over both axes and the tuning set (each "
        "SCENARIO at --seeds seeds), subject to RMS tau and chatter_tau within budgets per axis; diverged "
        "trials are infeasible. The study is DIR/study.db (SQLite, readable with Optuna); writes "
        "DIR/tuned.toml (the scenario with the best gains as variant V_tuned), DIR/tune.json and "
        "DIR/convergence.png (docs/contest.md).", run)
    s.add_argument("scenario", nargs="+", metavar="SCENARIO",
                   help="scenario TOML file(s) or shipped name(s): the tuning set (each must have the variant)")
    s.add_argument("--variant", required=True, metavar="V",
                   help="the variant whose controller is tuned; a built-in kind's name a scenario lacks (e.g. pd) "
                   "adds that kind at its default gains as variant V")
    s.add_argument("--trials", type=POSITIVE_INT, default=30, metavar="N",
                   help="complete trials the study should have (default 30; with --resume: the new total)")
    s.add_argument("--seeds", type=POSITIVE_INT, default=1, metavar="K",
                   help="seeds per scenario in the tuning set: its simulation.seed + 0..K-1 (default 1)")
    s.add_argument("--plant-perturbation", type=FRACTION, default=0.0, metavar="F",
                   help="each seed's plant parameters drawn within ± F of the scenario's, as a sweep's "
                   "plant_perturbation (the controller's model stays the nominal one; default 0)")
    s.add_argument("--duration", type=SECONDS, metavar="S", help="run length, simulated s (default the scenario's)")
    s.add_argument("--sampler", choices=("tpe", "cmaes"), default="tpe",
                   help="Optuna's TPE with constraints (default) or CMA-ES (infeasible trials penalised)")
    s.add_argument("--seed", type=TUNE_SEED, metavar="N",
                   help="the sampler's seed (default 0; with --resume: the study's, which another refuses)")
    s.add_argument("--torque-budget", type=PER_AXIS, metavar="PAN,TILT",
                   help="RMS tau budget per axis, N·m (default: compare.baseline's on the tuning set × 1.05)")
    s.add_argument("--chatter-budget", type=PER_AXIS, metavar="PAN,TILT",
                   help="chatter_tau budget per axis, N·m above 3 Hz (default: 0.25 × the torque budget)")
    cluster_flags(s, "trial")
    s.add_argument("--out", metavar="DIR", help="study folder (default runs/tune/<scenario>_<variant>)")
    s.add_argument("--resume", action="store_true", help="add trials to the study in DIR up to --trials")
    s.add_argument("--json", action="store_true", help="print tune.json's contents instead of the summary")
    progress_flag(s)
    return s


def _with_variant(sc, variant: str):  # noqa: ANN001, ANN202 - a Scenario
    """``sc``, or, when it has no variant ``variant`` and that names a built-in kind other than the hybrid law,
    ``sc`` with ``[variants.<kind>] controller = { kind = "<kind>" }`` added (``tune paper --variant pd``)."""
    from ..control.base import KINDS
    from ..scenario.schema import scenario_from_dict

    if variant in sc.variants:
        return sc
    if variant not in KINDS or variant in ("hybrid",):
        raise UserError(f"--variant: {variant!r} is not in {sc.path} (has {', '.join(sc.variants)}) and is not a "
                        f"built-in kind to add as one")
    import copy

    raw = copy.deepcopy(sc.raw)  # the merged table: a scenario that extends another has several files' texts
    raw.setdefault("variants", {})[variant] = {"controller": {"kind": variant}}
    text = f'{sc.text.rstrip()}\n\n[variants.{variant}]\ncontroller = {{ kind = "{variant}" }}\n'
    return scenario_from_dict(raw, sc.path, text, sc.origins)


def run(args: argparse.Namespace) -> int:
    from ..sweep.tune import TuneSet, tune

    workers, threads, timeout = cluster_size(args)
    scenarios = [_with_variant(load(a), args.variant) for a in args.scenario]
    for sc in scenarios:
        if args.duration is not None and args.duration * sc.simulation.control_rate < 1:
            raise UserError(f"--duration: shorter than one control tick of {sc.path}, got {args.duration:g}")
    out = Path(args.out) if args.out else Path("runs") / "tune" / f"{scenarios[0].name}_{args.variant}"
    tset = TuneSet(scenarios, args.variant, args.seeds, args.plant_perturbation, args.duration)
    try:
        summary = tune(tset, out, args.trials, workers=workers, scheduler=args.scheduler, resume=args.resume,
                       sampler=args.sampler, seed=args.seed, torque_budget=args.torque_budget,
                       chatter_budget=args.chatter_budget, progress=not args.no_progress, scheduler_timeout=timeout,
                       threads=threads)
    except KeyboardInterrupt:
        kept = (out / "study.db").is_file()
        print("interrupted: " + (f"the finished trials are kept in {out / 'study.db'} (--resume continues)" if kept
                                 else "no trial had finished; nothing was kept"), file=sys.stderr)
        return EXIT_INTERRUPTED
    wrote = ["tune.json", "convergence.png"] + (["tuned.toml"] if summary["best_params"] is not None else [])
    if args.json:
        print(json.dumps(summary, indent=2))
        print("wrote " + ", ".join(str(out / w) for w in wrote))
    else:
        print("\n".join(summary_lines(summary, out, wrote)))
    return 0


def summary_lines(summary: dict, out: Path, wrote: list[str]) -> list[str]:
    """Three lines: the best feasible value (deg) and its parameters; the trials' counts; where the files are."""
    from ..sweep.tune import STUDY_FILE, STUDY_NAME, trial_counts

    if summary["best_params"] is None:
        best = "best: no feasible trial, no tuned.toml (raise --trials or the budgets)"
    else:
        params = ", ".join(f"{k}={v:.4g}" for k, v in summary["best_params"].items())
        best = f"best: mean RMS e {summary['best_value']:.4g} deg at {params}"
    c = trial_counts(out / STUDY_FILE, STUDY_NAME)
    counts = (f"trials: {c['complete']} complete ({c['feasible']} feasible, {c['complete'] - c['feasible']} "
              f"infeasible), {c['pruned']} pruned, {c['failed']} failed")
    return [best, counts, f"wrote {out}/: {', '.join(wrote)} (study: {STUDY_FILE})"]
