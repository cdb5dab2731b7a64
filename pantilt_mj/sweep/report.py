"""Paired statistics of a sweep store: a table and verdicts on stdout, ``report.json``, ``report.csv``,
``report.md`` and PNG pictures.

A *comparison* is a pair of variants (A, B) — each variant against the
baseline, and any ``--pair A:B`` — on one metric (per axis: worst |e|, RMS e,
RMS τ; lower is better). Runs pair by (point, seed). A pair is *used* when
both runs completed with finite positive values; otherwise it is left out
and counted, never averaged silently: ``n_failed`` (either run failed: the
controller raised, a value was refused), ``n_diverged`` (either diverged),
``n_missing`` (a run not in the store yet), ``n_undefined`` (completed, but the
metric is not a positive number). Over the used pairs: the geometric mean
ratio A / B with its 95 % interval (:mod:`pantilt_mj.analysis.stats`: Student-t
on the paired log-ratios, BCa from ``BCA_MIN_N`` pairs, none below ``MIN_N``;
the method and n in every cell), the win rate (ratio below 1) and the
absolute means of A and B. One verdict per comparison, corrected over all of
the report's comparisons by Holm's method. For each swept key with two
values or more, the same cell at each value, and the spread of those ratios.

A report reads a store (:func:`compute_report`) or rows held in memory (:func:`report_of_rows`: a pyarrow
Table or a list of row dicts, with what it needs of the manifest, :func:`sweep_manifest`).
"""

from __future__ import annotations

import csv
import io
import itertools
import re
import textwrap
from pathlib import Path

import numpy as np
import pyarrow as pa

from ..analysis.stats import BCA_MIN_N, CONFIDENCE, MIN_N, holm, interval, log_ratios
from ..errors import UserError
from ..output.files import atomic_write_bytes
from ..output.report import write_json
from ..plant.model import JOINTS
from .spec import Sweep, key_unit
from .store import read_manifest, row_schema, scan_rows

__all__ = ["CRITERIA", "compute_report", "report_of_rows", "report", "sweep_manifest", "rows_table", "format_report",
           "format_markdown", "print_report", "plot_report", "render_pictures", "metric_label", "comparisons",
           "PairedRows", "log_ticks", "fmt_num", "fmt_ci"]

CRITERIA = ("worst_e_deg", "rms_e_deg", "rms_tau")
_CRITERION = {"worst_e_deg": ("worst |e|", "°"), "rms_e_deg": ("RMS e", "°"), "rms_tau": ("RMS τ", "N·m")}
METRICS = tuple(f"{ax}_{c}" for ax in JOINTS for c in CRITERIA)
_EXCLUDED = ("failed", "diverged", "missing", "undefined")
_CSV_FIELDS = ("kind", "a", "b", "metric", "key", "value", "n", "n_diverged", "n_failed", "n_missing",
               "n_undefined", "method", "ratio", "ci_lo", "ci_hi", "wins", "win_rate", "mean_a", "mean_b", "unit",
               "verdict", "holds_after_holm", "runs", "diverged", "failed")


def metric_label(metric: str) -> str:
    """``pan_rms_e_deg`` → "pan RMS e"."""
    ax, _, c = metric.partition("_")
    return f"{ax} {_CRITERION[c][0]}"


def _unit(metric: str) -> str:
    return _CRITERION[metric.partition("_")[2]][1]


def comparisons(variants: list[str], baseline: str, pairs: list[tuple[str, str]]) -> list[tuple[str, str]]:
    """Each variant over ``baseline``, then ``pairs`` (A over B), without repeats; a name not among
    ``variants`` is a one-line UserError naming the flag."""
    if baseline not in variants:
        raise UserError(f"--baseline: {baseline!r} is not a variant of the sweep (has {', '.join(variants)})")
    for a, b in pairs:
        for v in (a, b):
            if v not in variants:
                raise UserError(f"--pair: {v!r} in {a}:{b} is not a variant of the sweep "
                                f"(has {', '.join(variants)})")
        if a == b:
            raise UserError(f"--pair: {a}:{b} compares a variant with itself")
    out: list[tuple[str, str]] = []
    for p in [(v, baseline) for v in variants if v != baseline] + list(pairs):
        if p not in out:
            out.append(p)
    return out


def rows_table(rows: list[dict], manifest: dict) -> pa.Table:
    """Row dicts (a store's rows, any extra keys ignored) as the Table a store's scan reads: the manifest's
    schema (a column a row lacks is null), sorted by (point, seed, variant)."""
    table = pa.Table.from_pylist(rows, schema=row_schema(manifest["axis_columns"]))
    return table.sort_by([("point", "ascending"), ("seed", "ascending"), ("variant", "ascending")])


def sweep_manifest(sweep: Sweep, sweep_file: str | None = None) -> dict:
    """What a report reads of a store's manifest, for ``sweep`` without a store: its file (``sweep_file``,
    default its path), description, variants, baseline, rows expected and axis columns and keys."""
    return {"sweep_file": str(sweep.path) if sweep_file is None else sweep_file,
            "description": sweep.spec.description, "variants": sweep.variants, "baseline": sweep.spec.baseline,
            "rows_expected": len(sweep.points) * len(sweep.variants), "axis_columns": sweep.columns,
            "axis_keys": {ax.column: ax.keys for ax in sweep.spec.axes}}


class PairedRows:
    """A sweep's rows (a Table as :func:`~pantilt_mj.sweep.store.scan_rows` reads it: sorted, one per (point,
    variant, seed)), indexed by (point, seed) and variant; ``damage``: what the scan found wrong, or ""."""

    def __init__(self, table: pa.Table, damage: str = "") -> None:
        self.damage = damage  # unreadable files skipped, duplicates dropped: said in the report
        self.cols = {n: table.column(n).to_pylist() for n in table.column_names}
        self.num_rows = table.num_rows
        self.keys = sorted({(p, s) for p, s in zip(self.cols["point"], self.cols["seed"])})
        self.points = len({p for p, _ in self.keys})
        at = {k: i for i, k in enumerate(self.keys)}
        self.index: dict[str, np.ndarray] = {}
        for i, (p, s, v) in enumerate(zip(self.cols["point"], self.cols["seed"], self.cols["variant"])):
            self.index.setdefault(v, np.full(len(self.keys), -1))[at[(p, s)]] = i
        self.status = np.asarray(self.cols["status"] + ["missing"], dtype=object)  # index -1: missing

    @classmethod
    def of_store(cls, root: Path, manifest: dict) -> "PairedRows":
        """The rows of the store at ``root``."""
        scan = scan_rows(root, manifest)
        return cls(scan.table, scan.damage())

    def axis_values(self, column: str) -> list:
        """Per (point, seed): the value of an axis column (the same for every variant of a point)."""
        val: dict[int, object] = {}
        for p, x in zip(self.cols["point"], self.cols[column]):
            val.setdefault(p, x)
        return [val[p] for p, _ in self.keys]

    def metric(self, idx: np.ndarray, metric: str) -> np.ndarray:
        col = np.asarray([np.nan if x is None else x for x in self.cols[metric]] + [np.nan], dtype=float)
        return col[idx]

    def pair(self, a: str, b: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Row indices of A and B per (point, seed) (-1: missing) and each key's class: "completed",
        "failed", "diverged" or "missing" (the first that applies to either run, in that order)."""
        none = np.full(len(self.keys), -1)
        ia, ib = self.index.get(a, none), self.index.get(b, none)
        sa, sb = self.status[ia], self.status[ib]
        cls = np.full(len(self.keys), "completed", dtype=object)
        for c in ("missing", "diverged", "failed"):
            cls[(sa == c) | (sb == c)] = c
        return ia, ib, cls


def _cell(rows: PairedRows, pair: tuple[np.ndarray, np.ndarray, np.ndarray], metric: str,
          sel: np.ndarray | None = None) -> tuple[dict, np.ndarray]:
    """One comparison cell over the keys ``sel`` (default all): the statistics and the used log-ratios."""
    ia, ib, cls = pair
    sel = np.ones(len(cls), bool) if sel is None else sel
    va, vb = rows.metric(ia, metric), rows.metric(ib, metric)
    ok = sel & (cls == "completed")
    good = ok & np.isfinite(va) & np.isfinite(vb) & (va > 0) & (vb > 0)
    d = log_ratios(va[good], vb[good])
    iv = interval(d)
    cell = {"n": iv.n, **{f"n_{c}": int(np.sum(sel & (cls == c))) for c in _EXCLUDED[:3]},
            "n_undefined": int(np.sum(ok & ~good)), "method": iv.method, "ratio": iv.ratio, "ci": [iv.lo, iv.hi],
            "wins": iv.wins, "win_rate": iv.win_rate,
            "mean_a": float(np.mean(va[good])) if iv.n else None,
            "mean_b": float(np.mean(vb[good])) if iv.n else None, "unit": _unit(metric)}
    return cell, d


def _excluded(cell: dict) -> str:
    """"1 diverged, 2 failed" for the pairs a cell left out ("" when none)."""
    return ", ".join(f"{cell[f'n_{c}']} {c}" for c in _EXCLUDED if cell[f"n_{c}"])


def _verdict(a: str, b: str, metric: str, cell: dict, held: bool, m: int, unit: str) -> dict:
    what = metric_label(metric)
    left = _excluded(cell)
    tail = f"; left out: {left}" if left else ""
    if cell["ci"][0] is None:
        v = "n too small"
        text = f"{a} vs {b} on {what}: n too small ({cell['n']} {unit}, an interval needs {MIN_N}){tail}"
        return {"a": a, "b": b, "metric": metric, "verdict": v, "holds_after_holm": None, "comparisons": m,
                "text": text}
    r = f"ratio {cell['ratio']:#.3g} [{cell['ci'][0]:#.3g}, {cell['ci'][1]:#.3g}] ({cell['method']}, n = {cell['n']})"
    wins = f"{cell['wins']}/{cell['n']} {unit}"
    if cell["ci"][0] <= 1.0 <= cell["ci"][1]:
        v = "no difference shown"
        text = f"no difference shown between {a} and {b} on {what}: {r}, {a} lower on {wins}"
        held_key = None
    else:
        v = "better" if cell["ratio"] < 1 else "worse"
        verb = "beats" if v == "better" else "loses to"
        holm_text = "holds" if held else "does not hold"
        text = f"{a} {verb} {b} on {what}: {r}, {a} lower on {wins}, {holm_text} after Holm correction over {m} " \
               f"comparisons"
        held_key = held
    return {"a": a, "b": b, "metric": metric, "verdict": v, "holds_after_holm": held_key, "comparisons": m,
            "text": text + tail}


def _values(col: list) -> list:
    return sorted({v for v in col if v is not None}, key=lambda v: (isinstance(v, str), v))


def axis_label(manifest: dict, column: str) -> str:
    """An axis column with its unit: "observer.eps2 (s)"; tied keys with one unit share it."""
    units = {key_unit(k) for k in manifest.get("axis_keys", {}).get(column, [column])}
    unit = units.pop() if len(units) == 1 else ""
    return f"{column} ({unit})" if unit else column


def compute_report(root: Path, baseline: str | None = None, pairs: list[tuple[str, str]] | None = None) -> dict:
    """The report of the store at ``root`` (see the module docstring); also what report.json holds.
    ``baseline``: default the sweep's; ``pairs``: more (A, B) comparisons."""
    manifest = read_manifest(root)
    return report(PairedRows.of_store(root, manifest), manifest, baseline, pairs, store=str(root))


def report_of_rows(rows: pa.Table | list[dict], manifest: dict, baseline: str | None = None,
                   pairs: list[tuple[str, str]] | None = None) -> tuple[dict, PairedRows]:
    """The report of rows held in memory (a Table as a store's scan reads it, or row dicts: :func:`rows_table`)
    and the rows as it read them; ``manifest``: at least what :func:`sweep_manifest` gives."""
    table = rows if isinstance(rows, pa.Table) else rows_table(rows, manifest)
    paired = PairedRows(table)
    return report(paired, manifest, baseline, pairs), paired


def report(rows: PairedRows, manifest: dict, baseline: str | None = None,
           pairs: list[tuple[str, str]] | None = None, store: str = "") -> dict:
    """The report of ``rows`` (module docstring) under ``manifest`` (a store's, or :func:`sweep_manifest`'s:
    ``version`` and ``git_commit`` are "" when it has none); ``store``: where the rows are kept, or ""."""
    variants = manifest["variants"]
    baseline = manifest["baseline"] if baseline is None else baseline
    comps = comparisons(variants, baseline, pairs or [])
    unit = "seeds" if rows.points <= 1 else "pairs"
    rep: dict[str, object] = {
        "store": store, "sweep_file": manifest["sweep_file"], "description": manifest.get("description", ""),
        "baseline": baseline, "rows": rows.num_rows, "rows_expected": manifest["rows_expected"],
        "complete": rows.num_rows >= manifest["rows_expected"], "git_commit": manifest.get("git_commit", ""),
        "version": manifest.get("version", ""), "damage": rows.damage,
        "statistics": {"estimate": "geometric mean of the paired ratios A / B (lower is better)",
                       "confidence": CONFIDENCE, "methods": {
                           "n too small": f"n < {MIN_N}: no interval",
                           "t": f"{MIN_N} <= n < {BCA_MIN_N}: Student-t on the paired log-ratios",
                           "BCa": f"n >= {BCA_MIN_N}: BCa bootstrap of the mean log-ratio (scipy, seeded)"},
                       "correction": "Holm over every comparison of this report", "paired_by": "point and seed",
                       "unit": unit},
        "failures": {}, "pairs": {}, "verdicts": [], "sensitivity": {},
    }
    status = np.asarray(rows.cols["status"], dtype=object)
    var = np.asarray(rows.cols["variant"], dtype=object)
    for v in variants:
        mine = var == v
        rep["failures"][v] = {"runs": int(mine.sum()), "diverged": int(np.sum(status[mine] == "diverged")),
                              "failed": int(np.sum(status[mine] == "failed"))}
    axes_cols = [c for c in manifest["axis_columns"] if len(_values(rows.cols[c])) >= 2]
    samples: list[np.ndarray] = []
    order: list[tuple[str, str, str, dict]] = []
    for a, b in comps:
        pair = rows.pair(a, b)
        cells = {}
        for metric in METRICS:
            cells[metric], d = _cell(rows, pair, metric)
            samples.append(d)
            order.append((a, b, metric, cells[metric]))
        rep["pairs"].setdefault(a, {})[b] = cells
        sens: dict[str, object] = {}
        for key in axes_cols:
            kv = rows.axis_values(key)
            per: dict[str, object] = {}
            for metric in METRICS:
                levels = [{"value": val, **_cell(rows, pair, metric, np.asarray([x == val for x in kv]))[0]}
                          for val in _values(rows.cols[key])]
                r = [lv["ratio"] for lv in levels if lv["ratio"] is not None]
                per[metric] = {"levels": levels, "spread": float(max(r) - min(r)) if r else None}
            sens[key] = per
        rep["sensitivity"].setdefault(a, {})[b] = sens
    held = holm(samples, 1 - CONFIDENCE)
    rep["verdicts"] = [_verdict(a, b, metric, cell, h, len(order), unit)
                       for (a, b, metric, cell), h in zip(order, held)]
    rep["axis_labels"] = {c: axis_label(manifest, c) for c in axes_cols}
    return rep


def fmt_num(x: object, nd: int = 3) -> str:
    """A report number to ``nd`` decimals, "n/a" when there is none."""
    return "n/a" if x is None else f"{x:.{nd}f}"


def fmt_ci(lo_hi: list) -> str:
    """A report cell's 95 % interval, "[lo, hi]" to 3 decimals ("n too small" without one)."""
    lo, hi = lo_hi
    return "n too small" if lo is None or hi is None else f"[{lo:.3f}, {hi:.3f}]"


def _cells(rep: dict):  # noqa: ANN202 - iterator of (a, b, metric, cell)
    for a, per in rep["pairs"].items():
        for b, cells in per.items():
            for metric, cell in cells.items():
                yield a, b, metric, cell


def _header(rep: dict) -> list[str]:
    st = rep["statistics"]
    return [f"Sweep {rep['sweep_file']}: {rep['rows']} of {rep['rows_expected']} rows"
            + ("" if rep["complete"] else " (incomplete: --resume continues)")
            + (f"; damaged store: {rep['damage']} (sweep --resume --repair mends it)" if rep.get("damage") else ""),
            f"ratio = geometric mean of A / B paired by {st['paired_by']}, {st['confidence']:.0%} interval: "
            f"{st['methods']['t']}; {st['methods']['BCa']}; {st['methods']['n too small']}; "
            "win = A lower; left out = pairs with a run diverged / failed / missing"]


def format_report(rep: dict) -> str:
    """The report as text: the table of every comparison, the verdicts, failures, and what moves RMS e most."""
    lines = _header(rep)
    head = (f"{'A / B':<26} {'metric':<15} {'n':>4} {'left out':>9} {'method':>6} {'ratio':>7} {'95 % CI':>17} "
            f"{'win':>5} {'mean A':>9} {'mean B':>9}")
    lines += [head, "-" * len(head)]
    for a, b, metric, s in _cells(rep):
        left = sum(s[f"n_{c}"] for c in _EXCLUDED)
        lines.append(f"{a + ' / ' + b:<26} {metric_label(metric):<15} {s['n']:>4} {left:>9} {s['method']:>6} "
                     f"{fmt_num(s['ratio']):>7} {fmt_ci(s['ci']):>17} {fmt_num(s['win_rate'], 2):>5} "
                     f"{fmt_num(s['mean_a'], 4):>9} {fmt_num(s['mean_b'], 4):>9} {s['unit']}")
    lines.append("verdicts:")
    lines += [f"  {v['text']}" for v in rep["verdicts"]]
    lines.append("runs: " + "; ".join(f"{v} {f['runs']} ({f['diverged']} diverged, {f['failed']} failed)"
                                      for v, f in rep["failures"].items()))
    for a, per in rep["sensitivity"].items():
        for b, keys in per.items():
            if not keys:
                continue
            lines.append(f"what moves {a} / {b} on RMS e (spread of the per-value ratios, pan / tilt):")
            for k in sorted(keys, key=lambda k: -max(keys[k][f"{ax}_rms_e_deg"]["spread"] or 0 for ax in JOINTS)):
                pan, tilt = keys[k]["pan_rms_e_deg"], keys[k]["tilt_rms_e_deg"]
                lvl = ", ".join(f"{p['value']}: {fmt_num(p['ratio'])}/{fmt_num(t['ratio'])}"
                                + (f" (left out {_excluded(p)})" if _excluded(p) else "")
                                for p, t in zip(pan["levels"], tilt["levels"]))
                lines.append(f"  {k:<24} spread {fmt_num(pan['spread'])} / {fmt_num(tilt['spread'])}   ratios {lvl}")
    return "\n".join(lines)


def format_markdown(rep: dict, pictures: list[Path]) -> str:
    """``report.md``: the verdicts, the comparison table and the pictures, ready to paste."""
    st = rep["statistics"]
    out = [f"# Sweep report: {Path(rep['sweep_file']).name}", ""]
    if rep["description"]:
        out += [rep["description"], ""]
    out += [f"{rep['rows']} of {rep['rows_expected']} rows; package {rep['version']}, commit "
            f"{rep['git_commit'][:12]}.", "",
            f"Ratios are the geometric mean of A / B over runs paired by {st['paired_by']} (lower is better); "
            f"{st['confidence']:.0%} intervals: {st['methods']['t']}; {st['methods']['BCa']}; "
            f"{st['methods']['n too small']}. Pairs where a run diverged, failed or is missing are left out and "
            f"counted. Verdicts: {st['correction']} ({len(rep['verdicts'])}).", "", "## Verdicts", ""]
    out += [f"- {v['text']}" for v in rep["verdicts"]]
    out += ["", "## Comparisons", "",
            "| A | B | metric | n | diverged | failed | missing | method | ratio | 95 % CI | win rate | mean A | "
            "mean B |", "|---|---|---|---:|---:|---:|---:|---|---:|---|---:|---:|---:|"]
    for a, b, metric, s in _cells(rep):
        out.append(f"| {a} | {b} | {metric_label(metric)} | {s['n']} | {s['n_diverged']} | {s['n_failed']} | "
                   f"{s['n_missing']} | {s['method']} | {fmt_num(s['ratio'])} | {fmt_ci(s['ci'])} | "
                   f"{fmt_num(s['win_rate'], 2)} | {fmt_num(s['mean_a'], 4)} {s['unit']} | "
                   f"{fmt_num(s['mean_b'], 4)} {s['unit']} |")
    out += ["", "## Runs", "", "| variant | runs | diverged | failed |", "|---|---:|---:|---:|"]
    out += [f"| {v} | {f['runs']} | {f['diverged']} | {f['failed']} |" for v, f in rep["failures"].items()]
    if pictures:
        out += ["", "## Pictures", ""] + [f"![{p.stem}]({p.name})" for p in pictures]
    return "\n".join(out) + "\n"


def _csv_rows(rep: dict) -> list[dict]:
    def cell(kind: str, a: str, b: str, metric: str, s: dict, **extra: object) -> dict:
        return {"kind": kind, "a": a, "b": b, "metric": metric, **{k: s[k] for k in (
            "n", "n_diverged", "n_failed", "n_missing", "n_undefined", "method", "ratio", "wins", "win_rate",
            "mean_a", "mean_b", "unit")}, "ci_lo": s["ci"][0], "ci_hi": s["ci"][1], **extra}

    verdicts = {(v["a"], v["b"], v["metric"]): v for v in rep["verdicts"]}
    rows = [cell("pair", a, b, m, s, verdict=verdicts[(a, b, m)]["verdict"],
                 holds_after_holm=verdicts[(a, b, m)]["holds_after_holm"]) for a, b, m, s in _cells(rep)]
    rows += [{"kind": "runs", "a": v, **f} for v, f in rep["failures"].items()]
    for a, per in rep["sensitivity"].items():
        for b, keys in per.items():
            for k, metrics in keys.items():
                for m, s in metrics.items():
                    rows.append({"kind": "spread", "a": a, "b": b, "metric": m, "key": k, "ratio": s["spread"]})
                    rows += [cell("level", a, b, m, lv, key=k, value=lv["value"]) for lv in s["levels"]]
    return rows


def _write_csv(path: Path, rep: dict) -> None:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=_CSV_FIELDS, lineterminator="\n")
    w.writeheader()
    w.writerows(_csv_rows(rep))
    atomic_write_bytes(path, buf.getvalue().encode())


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name)


def _png(plt, fig) -> bytes:  # noqa: ANN001 - matplotlib.pyplot, a Figure
    """The figure as PNG bytes (110 dpi), the figure closed."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return buf.getvalue()


def log_ticks(axis, lo: float, hi: float) -> None:  # noqa: ANN001 - a matplotlib Axis
    """Readable ticks on a log axis spanning [lo, hi]: 1-2-5 labels over a wide span, a few evenly spaced
    round values over a narrow one (a ratio of 0.98-1.05), as plain numbers; minor ticks unlabelled."""
    from matplotlib.ticker import FixedLocator, FuncFormatter, LogLocator, MaxNLocator, NullFormatter, NullLocator

    if hi / lo >= 4:
        axis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
    else:
        axis.set_major_locator(FixedLocator([t for t in MaxNLocator(5).tick_values(lo, hi) if t > 0]))
        axis.set_minor_locator(NullLocator())
    axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:.4g}"))
    axis.set_minor_formatter(NullFormatter())


def _methods(cells: list[dict]) -> str:
    used = sorted({c["method"] for c in cells})
    ns = [c["n"] for c in cells]
    return f"{' / '.join(used)}, n = {min(ns)}-{max(ns)}" if min(ns) != max(ns) else f"{' / '.join(used)}, n = {ns[0]}"


def _caption(fig, text: str) -> None:  # noqa: ANN001
    fig.text(0.01, 0.01, "\n".join(textwrap.wrap(text, 110)), fontsize=7.5, va="bottom", ha="left")


def plot_report(rep: dict, root: Path) -> list[Path]:
    """The pictures of :func:`render_pictures` as PNGs beside the store at ``root``. Returns the files."""
    out = []
    for name, data in render_pictures(rep, PairedRows.of_store(root, read_manifest(root))).items():
        atomic_write_bytes(root / name, data)
        out.append(root / name)
    return out


def render_pictures(rep: dict, rows: PairedRows) -> dict[str, bytes]:
    """Per comparison: the RMS-e ratio against each swept key (geometric mean and 95 % interval per value,
    cells with left-out pairs marked), and a heatmap over each pair of swept keys (averaged over seeds and the
    other keys), from the report ``rep`` of ``rows``: file name → PNG bytes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = {}
    labels = rep["axis_labels"]
    for a, per in rep["sensitivity"].items():
        for b, keys in per.items():
            for k in keys:
                out.update([_ratio_plot(plt, rep, a, b, k, keys[k], labels[k])])
            for k1, k2 in itertools.combinations(list(keys), 2):
                out.update([_heatmap(plt, rep, rows, a, b, k1, k2)])
    return out


def _ratio_plot(plt, rep: dict, a: str, b: str, k: str, per: dict, xlabel: str) -> tuple[str, bytes]:  # noqa: ANN001
    from matplotlib.ticker import NullFormatter

    fig, axp = plt.subplots(figsize=(6.4, 4.6))
    xs = [lv["value"] for lv in per["pan_rms_e_deg"]["levels"]]
    numeric = all(isinstance(x, (int, float)) for x in xs)
    pos = np.asarray(xs, dtype=float) if numeric else np.arange(len(xs), dtype=float)
    cells = []
    marked = False
    for ax in JOINTS:
        lv = per[f"{ax}_rms_e_deg"]["levels"]
        cells += lv
        m = np.asarray([np.nan if x["ratio"] is None else x["ratio"] for x in lv], float)
        lo = np.asarray([np.nan if x["ci"][0] is None else x["ci"][0] for x in lv], float)
        hi = np.asarray([np.nan if x["ci"][1] is None else x["ci"][1] for x in lv], float)
        line, = axp.plot(pos, m, marker="o", label=ax)
        axp.fill_between(pos, lo, hi, color=line.get_color(), alpha=0.2, linewidth=0)
        for x, y, c in zip(pos, m, lv):
            left = _excluded(c)
            if left or c["ci"][0] is None:
                marked = True
                axp.plot([x], [y if np.isfinite(y) else 1.0], marker="x", color="red", markersize=9, mew=2)
                axp.annotate(f"n {c['n']}" + (f", {left}" if left else ""), (x, y if np.isfinite(y) else 1.0),
                             textcoords="offset points", xytext=(4, 6), fontsize=7, color="red")
    axp.axhline(1.0, color="grey", linestyle="--", linewidth=1)
    axp.set_yscale("log")
    axp.margins(x=0.1, y=0.08)
    log_ticks(axp.yaxis, *axp.get_ylim())
    if numeric and min(pos) > 0 and max(pos) / min(pos) >= 10:
        axp.set_xscale("log")
        axp.set_xticks(pos, [f"{x:g}" for x in xs])
        axp.xaxis.set_minor_formatter(NullFormatter())
    if not numeric:
        axp.set_xticks(pos, [str(x) for x in xs], rotation=30, ha="right")
    axp.set_xlabel(xlabel)
    axp.set_ylabel(f"RMS e ratio {a} / {b}")
    axp.set_title("\n".join(textwrap.wrap(f"{a} / {b}: RMS position error against {k}", 60)), fontsize=10)
    axp.legend(title="axis", fontsize=8, loc="best")
    others = [o for o in rep["axis_labels"] if o != k]
    over = "the seeds" + (f" and the other swept keys ({', '.join(others)})" if others else "")
    _caption(fig, f"Geometric mean of the paired ratios at each value, over {over}, "
                  f"with its 95 % interval ({_methods(cells)}). Below 1: {a} better."
                  + (" Red ✕: a value with pairs left out (diverged, failed, missing) or too few for an interval."
                     if marked else ""))
    fig.tight_layout(rect=(0, 0.1, 1, 1))
    return f"ratio_{_safe(a)}_over_{_safe(b)}_{_safe(k)}.png", _png(plt, fig)


def _heatmap(plt, rep: dict, rows: PairedRows, a: str, b: str, k1: str, k2: str) -> tuple[str, bytes]:  # noqa: ANN001
    """A per-axis grid of the RMS-e ratio over (k1, k2), computed from the rows per cell."""
    from matplotlib.colors import LogNorm
    from matplotlib.ticker import NullLocator

    pair = rows.pair(a, b)
    c1, c2 = rows.axis_values(k1), rows.axis_values(k2)
    v1, v2 = _values(rows.cols[k1]), _values(rows.cols[k2])
    others = [k for k in rep["axis_labels"] if k not in (k1, k2)]
    fig, axs = plt.subplots(1, len(JOINTS), figsize=(5.6 * len(JOINTS), 4.9))
    cells = []
    for axp, ax in zip(np.atleast_1d(axs), JOINTS):
        grid = np.full((len(v2), len(v1)), np.nan)
        for (i, x1), (j, x2) in itertools.product(enumerate(v1), enumerate(v2)):
            sel = np.asarray([p == x1 and q == x2 for p, q in zip(c1, c2)], dtype=bool)
            c, _ = _cell(rows, pair, f"{ax}_rms_e_deg", sel)
            cells.append(c)
            if c["ratio"] is not None:
                grid[j, i] = c["ratio"]
            left = _excluded(c)
            text = ("n/a" if c["ratio"] is None else f"{c['ratio']:.2f}") + (f"\n{left}" if left else "")
            axp.text(i, j, text, ha="center", va="center", fontsize=7, color="red" if left else "black")
        im = axp.imshow(grid, origin="lower", cmap="RdBu_r", norm=LogNorm(vmin=0.5, vmax=2.0), aspect="auto")
        axp.set_xticks(range(len(v1)), [f"{x:g}" if isinstance(x, float) else str(x) for x in v1])
        axp.set_yticks(range(len(v2)), [f"{x:g}" if isinstance(x, float) else str(x) for x in v2])
        axp.set_xlabel(rep["axis_labels"][k1])
        axp.set_ylabel(rep["axis_labels"][k2])
        axp.set_title(f"{ax}: RMS e ratio {a} / {b}", fontsize=10)
        cb = fig.colorbar(im, ax=axp)
        cb.set_ticks([0.5, 0.7, 1.0, 1.4, 2.0], labels=["0.5", "0.7", "1", "1.4", "2"])
        cb.ax.yaxis.set_minor_locator(NullLocator())
    over = "the seeds" + (f" and the other swept keys ({', '.join(others)})" if others else "")
    _caption(fig, f"Each cell: geometric mean of the paired RMS-e ratios {a} / {b}, averaged over {over} "
                  f"({_methods(cells)}); blue: {a} better, colour scale clipped to 0.5-2. Red text: pairs left out.")
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    return f"heatmap_{_safe(a)}_over_{_safe(b)}_{_safe(k1)}_{_safe(k2)}.png", _png(plt, fig)


def print_report(root: Path, baseline: str | None = None, pairs: list[tuple[str, str]] | None = None) -> dict:
    """Compute, print, and write report.json, report.csv, report.md and the PNGs of the store at ``root``."""
    rep = compute_report(root, baseline, pairs)
    print(format_report(rep))
    write_json(root / "report.json", rep)
    _write_csv(root / "report.csv", rep)
    pictures = plot_report(rep, root)
    atomic_write_bytes(root / "report.md", format_markdown(rep, pictures).encode())
    files = [root / "report.json", root / "report.csv", root / "report.md", *pictures]
    print("wrote " + ", ".join(str(f) for f in files))
    return rep
