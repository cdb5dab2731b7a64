"""The leaderboard: every listed controller over scenarios and seeds on the sweep engine, scored per scenario
and overall against a reference controller.

Each controller is one variant, defined the same way in every scenario: the
paper's three (``afb``, ``no_afb``, ``afb_desired``), a built-in kind (its
gains by the one gain rule, docs/controllers.md), or a user's ``module:Name``
(importable: installed or on PYTHONPATH); a ``--tuned`` file (the
``tuned.toml`` that ``pantilt-mj tune`` writes: a scenario with a variant
``<C>_tuned``) replaces controller C's table by the tuned one. Every
scenario's own variants, ``[expect]``, ``[compare]`` and ``[attribution]``
are dropped; the rest of the scenario (plant, sensors, events) is kept. Each
seed draws the plant's parameters within ± ``plant_perturbation`` (default
10 %) of the scenario's, the same draw for every controller (common random
numbers; the controllers keep the nominal model), so the seeds differ even in
a scenario without noise.

Score (lower is better). For controller C, scenario S and seed s, each
criterion k of :data:`WEIGHTS` gives a paired log-ratio to the reference R on
the same seed, ``ln(C / R)``, averaged over the two axes; a run that diverged
or failed counts as :data:`FAILED_RATIO` times the reference (``1 /
FAILED_RATIO`` when only the reference failed, 1 when both did). The seed's
composite is the weighted mean ``L(C, S, s) = Σ w_k ln-ratio_k / Σ w_k`` (over the
criteria defined on that seed). The scenario score is ``exp(mean_s L)`` with
its 95 % interval (:mod:`pantilt_mj.analysis.stats`: Student-t over the
seeds, BCa from 50); the overall score is ``exp`` of the mean over seeds of
the per-seed mean over scenarios (every scenario weighs the same), with its
interval over the seeds. The reference scores 1 by definition.
"""

from __future__ import annotations

import copy
import csv
import io
import json
import re
import textwrap
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..analysis.stats import interval
from ..control.base import KINDS
from ..errors import UserError
from ..output.files import atomic_write_bytes, link_problem
from ..plant.model import JOINTS
from .report import PairedRows, log_ticks
from .spec import Sweep, load_sweep
from .store import Store, open_store

__all__ = ["WEIGHTS", "FAILED_RATIO", "PAPER_VARIANTS", "DEFAULT_CONTROLLERS", "Board", "variant_name", "variant_table",
           "tuned_tables", "store_dirs", "write_sweep", "prepare", "score", "score_rows", "format_markdown",
           "board_png", "write_board"]

PLANT_PERTURBATION = 0.10
WEIGHTS = {"rms_e_deg": 0.4, "worst_e_deg": 0.2, "rms_tau": 0.2, "chatter_tau": 0.2}
FAILED_RATIO = 10.0
PAPER_VARIANTS: dict[str, dict] = {
    "afb": {"afb": True, "label": "hybrid, AFB", "controller": {"kind": "hybrid"}},
    "no_afb": {"afb": False, "label": "hybrid, no AFB", "controller": {"kind": "hybrid"}},
    "afb_desired": {"afb": True, "label": "hybrid, AFB, W(q̇d, q̈d)",
                    "controller": {"kind": "hybrid", "regressor": "desired"}},
}
DEFAULT_CONTROLLERS = ("afb", "no_afb", "afb_desired", *(k for k in KINDS if k != "hybrid"))
_DROPPED = ("variants", "expect", "compare", "attribution")


def variant_name(controller: str) -> str:
    """The controller's variant name in the generated files and stores (``pkg.mod:Name`` → ``pkg.mod-Name``:
    a variant name is letters, digits, ``_``, ``-`` and ``.``)."""
    return re.sub(r"[^A-Za-z0-9_.-]", "-", controller)


def variant_table(name: str, tuned: dict[str, dict]) -> dict:
    """The variant table of controller ``name`` (see the module docstring); a one-line UserError if unknown."""
    if name in tuned:
        return copy.deepcopy(tuned[name])
    if name in PAPER_VARIANTS:
        return copy.deepcopy(PAPER_VARIANTS[name])
    if name in KINDS and name != "hybrid" or re.fullmatch(r"[A-Za-z_][\w.]*:[A-Za-z_]\w*", name):
        return {"label": name, "controller": {"kind": name}}
    raise UserError(f"--controllers: unknown controller {name!r} (the paper's {', '.join(PAPER_VARIANTS)}, a "
                    f"built-in kind: {', '.join(k for k in KINDS if k != 'hybrid')}, or 'package.module:Name')")


def tuned_tables(files: list[Path]) -> tuple[dict[str, dict], dict[str, str]]:
    """Controller → its tuned variant table, and → the file, from ``tuned.toml`` files (variants ``<C>_tuned``)."""
    tables: dict[str, dict] = {}
    where: dict[str, str] = {}
    for f in files:
        try:
            raw = tomllib.loads(f.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
            raise UserError(f"--tuned: cannot read {f}: {exc}") from None
        found = {k.removesuffix("_tuned"): v for k, v in raw.get("variants", {}).items() if k.endswith("_tuned")}
        if not found:
            raise UserError(f"--tuned: {f} has no variant named <controller>_tuned")
        tables.update(found)
        where.update({c: str(f) for c in found})
    return tables, where


@dataclass
class Board:
    """What the leaderboard runs: controllers (the reference: no_afb if listed, else the first), scenario
    files, seeds, an optional run length (s), the tuned tables, and the plant's spread per seed (fraction)."""

    controllers: list[str]
    scenarios: list[Path]
    seeds: int
    duration: float | None
    tuned: dict[str, dict]
    tuned_from: dict[str, str]
    plant_perturbation: float = PLANT_PERTURBATION

    @property
    def reference(self) -> str:
        return "no_afb" if "no_afb" in self.controllers else self.controllers[0]


def _scenario_table(path: Path, board: Board) -> dict:
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise UserError(f"--scenarios: cannot read {path}: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise UserError(f"{path}: TOML syntax error: {exc}") from None
    for k in _DROPPED:
        raw.pop(k, None)
    raw.setdefault("name", path.stem)
    model = raw.get("plant", {}).get("model")
    if model is not None:  # the generated file lives elsewhere: the model stays the scenario's
        raw["plant"]["model"] = str((path.parent / model).resolve())
    raw["variants"] = {variant_name(c): variant_table(c, board.tuned) for c in board.controllers}
    return raw


def store_dirs(board: Board, out: Path) -> list[Path]:
    """Each scenario's sweep store, ``out/stores/<name>`` (its file's stem); a one-line UserError when two
    scenarios share a name."""
    names = [p.stem for p in board.scenarios]
    if len(set(names)) != len(names):
        raise UserError(f"--scenarios: two scenarios named alike ({', '.join(names)})")
    return [out / "stores" / name for name in names]


def write_sweep(board: Board, path: Path, out: Path) -> Sweep:
    """Write ``out/scenarios/<name>.toml`` and ``out/sweeps/<name>.toml`` for the board's scenario ``path``
    (``name``: its file's stem), and load and validate the sweep (one-line UserError)."""
    import tomli_w

    name = path.stem
    for d in ("scenarios", "sweeps"):
        (out / d).mkdir(parents=True, exist_ok=True)
    scen = out / "scenarios" / f"{name}.toml"
    atomic_write_bytes(scen, (f"# {path}: variants replaced by the leaderboard's controllers\n"
                              + tomli_w.dumps(_scenario_table(path, board))).encode())
    spec: dict[str, object] = {"base": f"../scenarios/{name}.toml", "description": f"leaderboard: {name}",
                               "variants": [variant_name(c) for c in board.controllers],
                               "baseline": variant_name(board.reference),
                               "seeds": board.seeds, "plant_perturbation": board.plant_perturbation}
    if board.duration is not None:
        spec["axes"] = [{"key": "simulation.duration", "values": [board.duration]}]
    sw_path = out / "sweeps" / f"{name}.toml"
    atomic_write_bytes(sw_path, tomli_w.dumps(spec).encode())
    return load_sweep(sw_path)


def prepare(board: Board, out: Path, force: bool) -> list[tuple[Sweep, Store]]:
    """Write and load each scenario's sweep (:func:`write_sweep`) and open each store ``out/stores/<name>``
    (resumed when it is there)."""
    jobs = []
    stores = store_dirs(board, out)
    names = [p.stem for p in board.scenarios]
    for target in [*(out / "scenarios" / f"{n}.toml" for n in names), *(out / "sweeps" / f"{n}.toml" for n in names),
                   *(d / "rows" for d in stores)]:  # before anything is written: no link followed under --out
        problem = link_problem(out, target)
        if problem:
            raise UserError(f"--out: {target}: {problem}; refused")
    for d in ("scenarios", "sweeps", "stores"):
        (out / d).mkdir(parents=True, exist_ok=True)
    for path, store_dir in zip(board.scenarios, stores):
        sweep = write_sweep(board, path, out)
        jobs.append((sweep, open_store(store_dir, sweep, resume=store_dir.exists() and not force, force=force)))
    return jobs


def _composite(rows: PairedRows, c: str, ref: str) -> tuple[np.ndarray, dict]:
    """Per seed: the composite log-ratio L of ``c`` over ``ref`` (NaN where no criterion is defined), and the
    scenario's absolute means and run counts of ``c``."""
    ia, ib, cls = rows.pair(c, ref)
    sa, sb = rows.status[ia], rows.status[ib]
    bad_a, bad_b = np.isin(sa, ("diverged", "failed")), np.isin(sb, ("diverged", "failed"))
    num = np.zeros(len(ia))
    den = np.zeros(len(ia))
    means: dict[str, float | None] = {}
    for k, w in WEIGHTS.items():
        per_axis = []
        for ax in JOINTS:
            va, vb = rows.metric(ia, f"{ax}_{k}"), rows.metric(ib, f"{ax}_{k}")
            with np.errstate(divide="ignore", invalid="ignore"):
                lr = np.log(va) - np.log(vb)
            lr[~np.isfinite(lr)] = np.nan
            lr[bad_a & ~bad_b] = np.log(FAILED_RATIO)
            lr[bad_b & ~bad_a] = -np.log(FAILED_RATIO)
            lr[bad_a & bad_b] = 0.0
            lr[(sa == "missing") | (sb == "missing")] = np.nan
            per_axis.append(lr)
            ok = (sa == "completed") & np.isfinite(va)
            means[f"{ax}_{k}"] = float(np.mean(va[ok])) if ok.any() else None
        lk = np.nanmean(np.vstack(per_axis), axis=0) if np.isfinite(np.vstack(per_axis)).any() else \
            np.full(len(ia), np.nan)
        defined = np.isfinite(lk)
        num[defined] += w * lk[defined]
        den[defined] += w
    with np.errstate(invalid="ignore", divide="ignore"):
        comp = np.where(den > 0, num / den, np.nan)
    runs = {"runs": int(np.sum(sa != "missing")), "diverged": int(np.sum(sa == "diverged")),
            "failed": int(np.sum(sa == "failed"))}
    return comp, {"means": means, **runs}


def _summary(d: np.ndarray) -> dict:
    iv = interval(d[np.isfinite(d)])
    return {"score": iv.ratio, "ci": [iv.lo, iv.hi], "method": iv.method, "n": iv.n}


def score(board: Board, jobs: list[tuple[Sweep, Store]]) -> dict:
    """The leaderboard's JSON of the stores ``jobs`` (:func:`score_rows`)."""
    return score_rows(board, {store.root.name: PairedRows.of_store(store.root, store.manifest) for _, store in jobs},
                      sorted({p.seed for sw, _ in jobs for p in sw.points}))


def score_rows(board: Board, stored: dict[str, PairedRows], seeds: list[int]) -> dict:
    """The leaderboard's JSON: per-scenario and overall scores (see the module docstring) of each scenario's
    rows (``stored``: its name → its sweep's rows) over ``seeds`` (every seed the sweeps run)."""
    ref = board.reference
    per_scenario: dict[str, dict] = {}
    overall_l = {c: np.full((len(stored), len(seeds)), np.nan) for c in board.controllers}
    for j, (name, rows) in enumerate(stored.items()):
        per_scenario[name] = {}
        at = {s: i for i, s in enumerate(seeds)}
        for c in board.controllers:
            comp, info = _composite(rows, variant_name(c), variant_name(ref))
            for (p, s), x in zip(rows.keys, comp):
                overall_l[c][j, at[s]] = x
            per_scenario[name][c] = {**_summary(comp), **info}
    overall = []
    for c in board.controllers:
        with np.errstate(invalid="ignore"):
            per_seed = np.nanmean(overall_l[c], axis=0) if np.isfinite(overall_l[c]).any() else np.array([])
        cells = per_scenario.values()
        overall.append({"controller": c, **_summary(np.asarray(per_seed)),
                        "diverged": sum(x[c]["diverged"] for x in cells), "failed": sum(x[c]["failed"] for x in cells),
                        "runs": sum(x[c]["runs"] for x in cells), "tuned": board.tuned_from.get(c)})
    overall.sort(key=lambda r: (r["score"] is None, r["score"] if r["score"] is not None else 0.0))
    for i, r in enumerate(overall, 1):
        r["rank"] = i
    return {"reference": ref, "controllers": board.controllers, "scenarios": list(per_scenario),
            "seeds": seeds, "duration_s": board.duration, "plant_perturbation": board.plant_perturbation,
            "weights": WEIGHTS, "failed_ratio": FAILED_RATIO,
            "normalisation": "per seed, the weighted mean over criteria of the axis-averaged log-ratio to the "
                             "reference; a diverged or failed run counts as failed_ratio times the reference",
            "overall": overall, "per_scenario": per_scenario}


def _f(x: float | None, nd: int = 3) -> str:
    return "n/a" if x is None else f"{x:.{nd}f}"


def _ci(ci: list) -> str:
    return "n too small" if ci[0] is None else f"[{ci[0]:.3f}, {ci[1]:.3f}]"


def format_markdown(lb: dict) -> str:
    """``leaderboard.md``: the overall table, then one table per scenario."""
    dur = "each scenario's length" if lb["duration_s"] is None else f"{lb['duration_s']:g} s"
    w = ", ".join(f"{k} {v:g}" for k, v in lb["weights"].items())
    out = ["# Leaderboard", "",
           f"{len(lb['controllers'])} controllers × {len(lb['scenarios'])} scenarios × {len(lb['seeds'])} seeds, "
           f"{dur} per run, each seed's plant within ±{lb['plant_perturbation']:.0%} of the scenario's. Score: geometric mean over seeds (and scenarios) of the weighted ratio to "
           f"`{lb['reference']}` (weights {w}; both axes; a diverged or failed run counts as "
           f"{lb['failed_ratio']:g}× the reference); lower is better; 95 % interval over the seeds.", "",
           "| rank | controller | score | 95 % CI | method, n | diverged | failed | runs | tuned |",
           "|---:|---|---:|---|---|---:|---:|---:|---|"]
    for r in lb["overall"]:
        out.append(f"| {r['rank']} | {r['controller']} | {_f(r['score'])} | {_ci(r['ci'])} | {r['method']}, "
                   f"{r['n']} | {r['diverged']} | {r['failed']} | {r['runs']} | {r['tuned'] or 'default gains'} |")
    for name, per in lb["per_scenario"].items():
        out += ["", f"## {name}", "",
                "| controller | score | 95 % CI | pan RMS e (°) | tilt RMS e (°) | pan worst e (°) | tilt worst e (°) "
                "| pan RMS τ (N·m) | tilt RMS τ (N·m) | pan chatter τ (N·m) | tilt chatter τ (N·m) | diverged | failed |",
                "|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
        for c, x in sorted(per.items(), key=lambda kv: (kv[1]["score"] is None, kv[1]["score"] or 0.0)):
            m = x["means"]
            out.append(f"| {c} | {_f(x['score'])} | {_ci(x['ci'])} | {_f(m['pan_rms_e_deg'], 4)} | "
                       f"{_f(m['tilt_rms_e_deg'], 4)} | {_f(m['pan_worst_e_deg'], 4)} | {_f(m['tilt_worst_e_deg'], 4)} | "
                       f"{_f(m['pan_rms_tau'])} | {_f(m['tilt_rms_tau'])} | {_f(m['pan_chatter_tau'])} | "
                       f"{_f(m['tilt_chatter_tau'])} | {x['diverged']} | {x['failed']} |")
    return "\n".join(out) + "\n"


def _csv(lb: dict) -> bytes:
    fields = ["kind", "scenario", "rank", "controller", "score", "ci_lo", "ci_hi", "method", "n", "diverged",
              "failed", "runs", *[f"{ax}_{k}" for ax in JOINTS for k in WEIGHTS]]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=fields, lineterminator="\n", extrasaction="ignore")
    w.writeheader()
    for r in lb["overall"]:
        w.writerow({"kind": "overall", **r, "ci_lo": r["ci"][0], "ci_hi": r["ci"][1]})
    for name, per in lb["per_scenario"].items():
        for c, x in per.items():
            w.writerow({"kind": "scenario", "scenario": name, "controller": c, **x, **x["means"],
                        "ci_lo": x["ci"][0], "ci_hi": x["ci"][1]})
    return buf.getvalue().encode()


def board_png(lb: dict) -> bytes:
    """``leaderboard.png``: each controller's overall score with its interval, and its score per scenario."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = lb["overall"][::-1]
    fig, ax = plt.subplots(figsize=(7.5, 1.2 + 0.45 * len(rows)))
    y = np.arange(len(rows))
    for i, r in enumerate(rows):
        for name in lb["scenarios"]:
            s = lb["per_scenario"][name][r["controller"]]["score"]
            if s is not None:
                ax.plot([s], [i], "|", color="grey", alpha=0.6, markersize=9)
        if r["score"] is not None:
            lo, hi = r["ci"] if r["ci"][0] is not None else (r["score"], r["score"])
            ax.errorbar([r["score"]], [i], xerr=[[r["score"] - lo], [hi - r["score"]]], fmt="o", color="C0",
                        capsize=3)
    ax.axvline(1.0, color="grey", linestyle="--", linewidth=1)
    ax.set_xscale("log")
    ax.margins(x=0.08)
    log_ticks(ax.xaxis, *ax.get_xlim())
    ax.set_yticks(y, [f"{r['rank']}. {r['controller']}" for r in rows])
    ax.set_xlabel(f"score: weighted ratio to {lb['reference']} (lower is better; log scale)")
    ax.set_title(f"Leaderboard: {len(lb['scenarios'])} scenarios × {len(lb['seeds'])} seeds", fontsize=10)
    fig.text(0.01, 0.01, "\n".join(textwrap.wrap(
        "Dot: overall score with its 95 % interval over the seeds; grey ticks: each scenario's score.", 110)),
        fontsize=7.5)
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return buf.getvalue()


def format_text(lb: dict) -> str:
    """The overall table as text (stdout)."""
    lines = [f"leaderboard: score = weighted ratio to {lb['reference']} (lower is better), 95 % interval over "
             f"{len(lb['seeds'])} seeds, {len(lb['scenarios'])} scenarios",
             f"{'rank':>4} {'controller':<22} {'score':>7} {'95 % CI':>17} {'diverged':>9} {'failed':>7}"]
    lines += [f"{r['rank']:>4} {r['controller']:<22} {_f(r['score']):>7} {_ci(r['ci']):>17} {r['diverged']:>9} "
              f"{r['failed']:>7}" for r in lb["overall"]]
    return "\n".join(lines)


def write_board(lb: dict, out: Path) -> list[Path]:
    """``out/leaderboard.json``, ``.csv``, ``.md`` and ``.png``, each written whole or not at all."""
    files = {"leaderboard.json": (json.dumps(lb, indent=1, allow_nan=False) + "\n").encode(),
             "leaderboard.csv": _csv(lb), "leaderboard.md": format_markdown(lb).encode(),
             "leaderboard.png": board_png(lb)}
    for name, data in files.items():
        atomic_write_bytes(out / name, data)
    return [out / n for n in files]
