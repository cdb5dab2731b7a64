"""Paired statistics of a sweep store, as a table, ``report.json``, ``report.csv`` and PNG pictures.

For each variant against the baseline, paired by (point, seed): the per-axis
ratios variant / baseline of worst-case |e|, RMS e and RMS τ over the pairs
where both runs completed — their mean and median with bootstrap 95 %
confidence intervals (``scipy.stats.bootstrap``, BCa, seeded, so the report is
deterministic), the win rate (ratio below 1) — and the failure rate
(diverged, or failed to run) of each variant. For each swept key with two
values or more, the mean ratio at each value (with its CI) and the spread of
those means: how much that key moves the answer.
"""

from __future__ import annotations

import csv
import io
import itertools
import math
import os
import re
import tempfile
import warnings
from pathlib import Path

import numpy as np

from ..plant.model import JOINTS
from ..output.report import write_json
from .store import read_manifest, read_rows

__all__ = ["CRITERIA", "compute_report", "format_report", "print_report", "bootstrap_ci"]

CRITERIA = ("worst_e_deg", "rms_e_deg", "rms_tau")
N_RESAMPLES = 4999
BCA_MAX = 2000
BOOTSTRAP_SEED = 20240601
_CSV_FIELDS = ("kind", "variant", "axis", "criterion", "key", "value", "n", "mean", "mean_lo", "mean_hi",
               "median", "median_lo", "median_hi", "win_rate", "spread")


def bootstrap_ci(x: np.ndarray, stat: str) -> tuple[float | None, float | None]:
    """95 % bootstrap CI of ``stat`` ("mean" or "median") of ``x``; (None, None) when undefined.

    BCa with N_RESAMPLES up to BCA_MAX samples; above, the percentile interval (BCa's jackknife
    costs n² and its correction vanishes at large n) with fewer resamples (n × resamples ≤ ~2.5e7,
    at least 999). Resamples go in batches of at most ~2e7 numbers."""
    from scipy.stats import bootstrap

    x = np.asarray(x, dtype=float)
    if len(x) < 3 or np.all(x == x[0]):
        return (None, None) if len(x) < 3 else (float(x[0]), float(x[0]))
    fn = np.mean if stat == "mean" else np.median
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        small = len(x) <= BCA_MAX
        res = bootstrap((x,), fn, n_resamples=N_RESAMPLES if small else max(999, 25_000_000 // len(x)),
                        confidence_level=0.95, method="BCa" if small else "percentile",
                        batch=max(1, min(N_RESAMPLES, 20_000_000 // len(x))),
                        rng=np.random.default_rng(BOOTSTRAP_SEED), vectorized=True)
    lo, hi = float(res.confidence_interval.low), float(res.confidence_interval.high)
    return (lo if math.isfinite(lo) else None, hi if math.isfinite(hi) else None)


def _summary(r: np.ndarray, medians: bool = True) -> dict:
    out: dict[str, object] = {"n": int(len(r))}
    if not len(r):
        return out | {"mean": None, "mean_ci": [None, None], "median": None, "median_ci": [None, None],
                      "win_rate": None}
    out["mean"] = float(np.mean(r))
    out["mean_ci"] = list(bootstrap_ci(r, "mean"))
    if medians:
        out["median"] = float(np.median(r))
        out["median_ci"] = list(bootstrap_ci(r, "median"))
    out["win_rate"] = float(np.mean(r < 1.0))
    return out


def _pairs(cols: dict, variant: str, baseline: str) -> tuple[np.ndarray, np.ndarray]:
    """Row indices (of ``variant``, of ``baseline``) paired by (point, seed)."""
    base = {(p, s): i for i, (p, s, v) in enumerate(zip(cols["point"], cols["seed"], cols["variant"]))
            if v == baseline}
    a, b = [], []
    for i, (p, s, v) in enumerate(zip(cols["point"], cols["seed"], cols["variant"])):
        if v == variant and (p, s) in base:
            a.append(i)
            b.append(base[(p, s)])
    return np.asarray(a, dtype=int), np.asarray(b, dtype=int)


def _values(col: list) -> list:
    return sorted({v for v in col if v is not None}, key=lambda v: (isinstance(v, str), v))


def compute_report(root: Path) -> dict:
    """The report of the store at ``root`` (see the module docstring); also what report.json holds."""
    manifest = read_manifest(root)
    table = read_rows(root, manifest)
    cols = {name: table.column(name).to_pylist() for name in table.column_names}
    baseline, variants = manifest["baseline"], manifest["variants"]
    status = np.asarray(cols["status"], dtype=object)
    rep: dict[str, object] = {
        "store": str(root), "sweep_file": manifest["sweep_file"], "description": manifest.get("description", ""),
        "baseline": baseline, "rows": table.num_rows, "rows_expected": manifest["rows_expected"],
        "complete": table.num_rows >= manifest["rows_expected"], "git_commit": manifest["git_commit"],
        "version": manifest["version"], "failures": {}, "ratios": {}, "sensitivity": {},
    }
    var = np.asarray(cols["variant"], dtype=object)
    for v in variants:
        mine = var == v
        n = int(mine.sum())
        rep["failures"][v] = {"runs": n,
                              "diverged_rate": float(np.mean(status[mine] == "diverged")) if n else None,
                              "failed_rate": float(np.mean(status[mine] == "failed")) if n else None}
    axes_cols = [c for c in manifest["axis_columns"] if len(_values(cols[c])) >= 2]
    for v in variants:
        if v == baseline:
            continue
        ia, ib = _pairs(cols, v, baseline)
        ok = (status[ia] == "completed") & (status[ib] == "completed") if len(ia) else np.zeros(0, bool)
        ia, ib = ia[ok], ib[ok]
        rep["ratios"][v] = {"pairs": int(len(ia)), "axes": {}}
        rep["sensitivity"][v] = {}
        ratio = {}
        for ax, c in itertools.product(JOINTS, CRITERIA):
            num = np.asarray([cols[f"{ax}_{c}"][i] for i in ia], dtype=float)
            den = np.asarray([cols[f"{ax}_{c}"][i] for i in ib], dtype=float)
            with np.errstate(divide="ignore", invalid="ignore"):
                r = num / den
            good = np.isfinite(r)
            ratio[(ax, c)] = (r[good], ia[good])
            rep["ratios"][v]["axes"].setdefault(ax, {})[c] = _summary(r[good])
        for key in axes_cols:
            per: dict[str, object] = {}
            for ax, c in itertools.product(JOINTS, CRITERIA):
                r, rows = ratio[(ax, c)]
                kv = [cols[key][i] for i in rows]
                levels = []
                for val in _values(cols[key]):
                    sel = np.asarray([x == val for x in kv], dtype=bool)
                    levels.append({"value": val, **_summary(r[sel], medians=False)})
                means = [lv["mean"] for lv in levels if lv["mean"] is not None]
                per.setdefault(ax, {})[c] = {"levels": levels,
                                             "spread": float(max(means) - min(means)) if means else None}
            rep["sensitivity"][v][key] = per
    return rep


def _fmt(x: object, nd: int = 3) -> str:
    return "n/a" if x is None else f"{x:.{nd}f}"


def _ci(lo_hi: list) -> str:
    lo, hi = lo_hi
    return "[n/a]" if lo is None or hi is None else f"[{lo:.3f}, {hi:.3f}]"


def format_report(rep: dict) -> str:
    """The report as text: headline ratios, failure rates, and which key moves the RMS-e ratio most."""
    lines = [f"Sweep {rep['sweep_file']}: {rep['rows']} of {rep['rows_expected']} rows"
             + ("" if rep["complete"] else " (incomplete: --resume continues)"),
             f"ratios variant / {rep['baseline']}, paired by point and seed (completed pairs); "
             "95 % bootstrap CIs; win = ratio below 1"]
    head = f"{'variant':<14} {'axis':<5} {'criterion':<12} {'n':>5} {'mean':>7} {'95 % CI':>17} " \
           f"{'median':>7} {'95 % CI':>17} {'win':>6}"
    lines += [head, "-" * len(head)]
    for v, r in rep["ratios"].items():
        for ax, crit in r["axes"].items():
            for c, s in crit.items():
                lines.append(f"{v:<14} {ax:<5} {c:<12} {s['n']:>5} {_fmt(s['mean']):>7} {_ci(s['mean_ci']):>17} "
                             f"{_fmt(s.get('median')):>7} {_ci(s.get('median_ci', [None, None])):>17} "
                             f"{_fmt(s['win_rate'], 2):>6}")
    lines.append("failures: " + "; ".join(
        f"{v} diverged {_fmt(f['diverged_rate'], 3)}, failed {_fmt(f['failed_rate'], 3)} of {f['runs']}"
        for v, f in rep["failures"].items()))
    for v, keys in rep["sensitivity"].items():
        if not keys:
            continue
        lines.append(f"what moves {v}'s RMS-e ratio (spread of the per-value means, pan / tilt):")
        order = sorted(keys, key=lambda k: -max(keys[k][ax]["rms_e_deg"]["spread"] or 0 for ax in JOINTS))
        for k in order:
            per = keys[k]
            lvl = ", ".join(
                f"{lv['value']}: {_fmt(lv['mean'])}/{_fmt(b['mean'])}"
                for lv, b in zip(per["pan"]["rms_e_deg"]["levels"], per["tilt"]["rms_e_deg"]["levels"]))
            lines.append(f"  {k:<24} spread {_fmt(per['pan']['rms_e_deg']['spread'])} / "
                         f"{_fmt(per['tilt']['rms_e_deg']['spread'])}   means {lvl}")
    return "\n".join(lines)


def _csv_rows(rep: dict) -> list[dict]:
    rows = []
    for v, r in rep["ratios"].items():
        for ax, crit in r["axes"].items():
            for c, s in crit.items():
                rows.append({"kind": "ratio", "variant": v, "axis": ax, "criterion": c, "n": s["n"],
                             "mean": s["mean"], "mean_lo": s["mean_ci"][0], "mean_hi": s["mean_ci"][1],
                             "median": s.get("median"), "median_lo": s.get("median_ci", [None])[0],
                             "median_hi": s.get("median_ci", [None, None])[1], "win_rate": s["win_rate"]})
    for v, f in rep["failures"].items():
        rows.append({"kind": "diverged_rate", "variant": v, "n": f["runs"], "mean": f["diverged_rate"]})
        rows.append({"kind": "failed_rate", "variant": v, "n": f["runs"], "mean": f["failed_rate"]})
    for v, keys in rep["sensitivity"].items():
        for k, per in keys.items():
            for ax, crit in per.items():
                for c, s in crit.items():
                    rows.append({"kind": "spread", "variant": v, "axis": ax, "criterion": c, "key": k,
                                 "spread": s["spread"]})
                    for lv in s["levels"]:
                        rows.append({"kind": "level", "variant": v, "axis": ax, "criterion": c, "key": k,
                                     "value": lv["value"], "n": lv["n"], "mean": lv["mean"],
                                     "mean_lo": lv["mean_ci"][0], "mean_hi": lv["mean_ci"][1],
                                     "win_rate": lv["win_rate"]})
    return rows


def _write_atomic(path: Path, data: bytes) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _write_csv(path: Path, rep: dict) -> None:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=_CSV_FIELDS, lineterminator="\n")
    w.writeheader()
    w.writerows(_csv_rows(rep))
    _write_atomic(path, buf.getvalue().encode())


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name)


def _savefig(fig, path: Path) -> None:  # noqa: ANN001 - matplotlib Figure
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    _write_atomic(path, buf.getvalue())


def plot_report(rep: dict, root: Path) -> list[Path]:
    """PNGs beside the store: the RMS-e ratio against each swept key (mean, 95 % CI band), and a heatmap
    of the mean ratio over each pair of swept keys (averaged over the others). Returns the files."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = []
    for v, keys in rep["sensitivity"].items():
        for k, per in keys.items():
            fig, axp = plt.subplots(figsize=(6, 4))
            levels = per["pan"]["rms_e_deg"]["levels"]
            xs = [lv["value"] for lv in levels]
            numeric = all(isinstance(x, (int, float)) for x in xs)
            pos = np.asarray(xs, dtype=float) if numeric else np.arange(len(xs), dtype=float)
            for ax in JOINTS:
                lv = per[ax]["rms_e_deg"]["levels"]
                m = np.asarray([x["mean"] if x["mean"] is not None else np.nan for x in lv], dtype=float)
                lo = np.asarray([x["mean_ci"][0] if x["mean_ci"][0] is not None else np.nan for x in lv], float)
                hi = np.asarray([x["mean_ci"][1] if x["mean_ci"][1] is not None else np.nan for x in lv], float)
                line, = axp.plot(pos, m, marker="o", label=ax)
                axp.fill_between(pos, lo, hi, color=line.get_color(), alpha=0.2, linewidth=0)
            axp.axhline(1.0, color="grey", linestyle="--", linewidth=1)
            if numeric and min(pos) > 0 and max(pos) / min(pos) >= 10:
                axp.set_xscale("log")
            if not numeric:
                axp.set_xticks(pos, [str(x) for x in xs], rotation=30, ha="right")
            axp.set_xlabel(k)
            axp.set_ylabel(f"RMS e ratio {v} / {rep['baseline']}")
            axp.set_title(f"{v} / {rep['baseline']} against {k} (mean, 95 % CI)")
            axp.legend()
            fig.tight_layout()
            path = root / f"ratio_{_safe(v)}_{_safe(k)}.png"
            _savefig(fig, path)
            plt.close(fig)
            out.append(path)
    return out + _heatmaps(rep, root, plt)


def _heatmaps(rep: dict, root: Path, plt) -> list[Path]:  # noqa: ANN001 - matplotlib.pyplot
    table = read_rows(root)
    cols = {n: table.column(n).to_pylist() for n in table.column_names}
    status = np.asarray(cols["status"], dtype=object)
    out = []
    for v, keys in rep["sensitivity"].items():
        ia, ib = _pairs(cols, v, rep["baseline"])
        ok = (status[ia] == "completed") & (status[ib] == "completed") if len(ia) else np.zeros(0, bool)
        ia, ib = ia[ok], ib[ok]
        for k1, k2 in itertools.combinations(list(keys), 2):
            v1, v2 = _values(cols[k1]), _values(cols[k2])
            fig, axs = plt.subplots(1, len(JOINTS), figsize=(5.2 * len(JOINTS), 4.2))
            for axp, ax in zip(np.atleast_1d(axs), JOINTS):
                num = np.asarray([cols[f"{ax}_rms_e_deg"][i] for i in ia], float)
                den = np.asarray([cols[f"{ax}_rms_e_deg"][i] for i in ib], float)
                r = num / den
                a1 = [cols[k1][i] for i in ia]
                a2 = [cols[k2][i] for i in ia]
                grid = np.full((len(v2), len(v1)), np.nan)
                for i, x1 in enumerate(v1):
                    for j, x2 in enumerate(v2):
                        sel = np.asarray([p == x1 and q == x2 for p, q in zip(a1, a2)], dtype=bool)
                        if sel.any():
                            grid[j, i] = float(np.mean(r[sel]))
                im = axp.imshow(grid, origin="lower", cmap="RdBu_r", vmin=0.0, vmax=2.0, aspect="auto")
                for i in range(len(v1)):
                    for j in range(len(v2)):
                        if np.isfinite(grid[j, i]):
                            axp.text(i, j, f"{grid[j, i]:.2f}", ha="center", va="center", fontsize=8)
                axp.set_xticks(range(len(v1)), [f"{x:g}" if isinstance(x, float) else str(x) for x in v1])
                axp.set_yticks(range(len(v2)), [f"{x:g}" if isinstance(x, float) else str(x) for x in v2])
                axp.set_xlabel(k1)
                axp.set_ylabel(k2)
                axp.set_title(f"{ax}: RMS e {v} / {rep['baseline']}")
                fig.colorbar(im, ax=axp)
            fig.tight_layout()
            path = root / f"heatmap_{_safe(v)}_{_safe(k1)}_{_safe(k2)}.png"
            _savefig(fig, path)
            plt.close(fig)
            out.append(path)
    return out


def print_report(root: Path) -> dict:
    """Compute, print, and write report.json, report.csv and the PNGs of the store at ``root``."""
    rep = compute_report(root)
    print(format_report(rep))
    write_json(root / "report.json", rep)
    _write_csv(root / "report.csv", rep)
    files = [root / "report.json", root / "report.csv", *plot_report(rep, root)]
    print("wrote " + ", ".join(str(f) for f in files))
    return rep
