"""The board docs/leaderboard.md documents: ``pantilt-mj leaderboard --scenarios paper,noisy_encoder,
payload_step,periodic_disturbance --seeds 4 --duration 18.85``, every task of each scenario's generated sweep a
``leaderboard.task`` job (its row exactly as the leaderboard's store keeps it), scored from the stored rows by
the leaderboard's own code (:func:`pantilt_mj.sweep.leaderboard.score_rows`): the ranking in short, the
board's ``leaderboard.md`` and ``docs/leaderboard.png``.
"""

from __future__ import annotations

import re
import tempfile
from functools import lru_cache
from pathlib import Path

from ...sweep.leaderboard import (DEFAULT_CONTROLLERS, PLANT_PERTURBATION, Board, board_png, format_markdown,
                                  score_rows, write_sweep)
from ...sweep.report import PairedRows, fmt_ci, fmt_num, rows_table, sweep_manifest
from ..base import Experiment, Job, Results, evaluator, job
from ..jobs import job_inputs, scenario_file, task_row

__all__ = ["EXPERIMENTS", "BOARD", "board_jobs", "board"]

#: the board's scenarios (refs under scenarios/), seeds 0..SEEDS-1, run length (s: 3 periods of eq (42))
SCENARIOS = ("paper.toml", "noisy_encoder.toml", "payload_step.toml", "periodic_disturbance.toml")
SEEDS = 4
DURATION_S = 18.85
#: what every job of the board names: the board it belongs to (a task is regenerated from it)
BOARD = {"controllers": list(DEFAULT_CONTROLLERS), "seeds": SEEDS, "duration": DURATION_S,
         "plant_perturbation": PLANT_PERTURBATION}
#: the ranking's column heads
_SHORT = {"paper": "paper", "noisy_encoder": "noisy enc.", "payload_step": "payload",
          "periodic_disturbance": "periodic dist."}


def _board(refs: tuple[str, ...], controllers: tuple[str, ...], seeds: int, duration: float | None,
           plant_perturbation: float) -> Board:
    return Board(list(controllers), [scenario_file(r) for r in refs], seeds, duration, {}, {}, plant_perturbation)


@lru_cache(maxsize=8)
def _sweep(ref: str, controllers: tuple[str, ...], seeds: int, duration: float | None,
           plant_perturbation: float):  # noqa: ANN202 - (sweep.spec.Sweep, tempfile.TemporaryDirectory)
    """The leaderboard's generated sweep of scenario ``ref`` (written to a folder of its own, kept while this
    process holds the sweep: a point's scenario is built against it) and the folder."""
    folder = tempfile.TemporaryDirectory(prefix="pantilt-board-")
    b = _board((ref,), controllers, seeds, duration, plant_perturbation)
    return write_sweep(b, b.scenarios[0], Path(folder.name)), folder


def _sweep_of(ref: str, a: dict):  # noqa: ANN202 - sweep.spec.Sweep
    return _sweep(ref, tuple(a["controllers"]), a["seeds"], a["duration"], a["plant_perturbation"])[0]


@evaluator("leaderboard.task")
def _task(a: dict) -> dict:
    """The row the leaderboard's store keeps for scenario ``a["scenario"]``'s (point, variant, seed) of the board
    ``a`` names (controllers, seeds, duration s, plant_perturbation), less its wall times."""
    return task_row(_sweep_of(a["scenario"], a), a["point"], a["variant"], a["seed"])


def board_jobs() -> list[Job]:
    """Every task of the board, scenario by scenario in the sweep's order: id ``NAME/p{point}/{variant}/s{seed}``."""
    out = []
    for ref in SCENARIOS:
        sw = _sweep_of(ref, BOARD)
        out += [job(f"{Path(ref).stem}/p{p.point}/{v}/s{p.seed}", "leaderboard.task", scenario=ref, point=p.point,
                    variant=v, seed=p.seed, **BOARD) for p in sw.points for v in sw.variants]
    return out


def board(res: Results) -> dict:
    """The leaderboard's JSON (what ``leaderboard.json`` holds) from the stored rows."""
    by: dict[str, list[dict]] = {}
    for r in res.rows("leaderboard"):
        by.setdefault(r["args"]["scenario"], []).append(r["out"])
    stored, seeds = {}, set()
    for ref in SCENARIOS:
        sw = _sweep_of(ref, BOARD)
        stored[Path(ref).stem] = PairedRows(rows_table(by[ref], sweep_manifest(sw)))
        seeds |= {p.seed for p in sw.points}
    b = _board(SCENARIOS, tuple(BOARD["controllers"]), SEEDS, DURATION_S, PLANT_PERTURBATION)
    return score_rows(b, stored, sorted(seeds))


def _render(res: Results) -> dict[str, str]:
    """The ranked table (overall score, its interval, each scenario's score) and the board's leaderboard.md less
    its title, its scenario headings a level down."""
    lb = board(res)
    out = ["| # | controller | score | 95 % CI | " + " | ".join(_SHORT.get(n, n) for n in lb["scenarios"]) + " |",
           "|---:|---|---:|---|" + "---:|" * len(lb["scenarios"])]
    for r in lb["overall"]:
        cells = [fmt_num(lb["per_scenario"][n][r["controller"]]["score"], 2) for n in lb["scenarios"]]
        out.append(f"| {r['rank']} | {r['controller']} | {fmt_num(r['score'])} | {fmt_ci(r['ci'])} | "
                   + " | ".join(cells) + " |")
    full = format_markdown(lb)
    full = full.split("\n", 2)[2] if full.startswith("# ") else full
    return {"leaderboard": "\n".join(out), "leaderboard.full": re.sub(r"^## ", "### ", full, flags=re.M).rstrip("\n")}


EXPERIMENTS = [
    Experiment("leaderboard", "the leaderboard of docs/leaderboard.md: 10 controllers x 4 scenarios x 4 seeds, "
               "18.85 s per run, each seed's plant within ±10 %", ("leaderboard", "leaderboard.full"), board_jobs,
               _render, inputs=lambda: job_inputs(board_jobs()),
               figures=lambda res: {"docs/leaderboard.png": board_png(board(res))}),
]
