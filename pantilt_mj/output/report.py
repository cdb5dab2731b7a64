"""Reports from finished runs: JSON files, Tables 1-2 as text, the robustness table (text, CSV, JSON).

Formatting only; the numbers come from :mod:`pantilt_mj.sim.metrics` and
:mod:`pantilt_mj.runner`, and the files are written by the CLI through
:class:`pantilt_mj.output.files.Outputs` (staged, renamed into place together).
"""

from __future__ import annotations

import json
import textwrap
import unicodedata
from pathlib import Path

from .files import atomic_write_json

__all__ = ["write_json", "format_tables", "format_attribution", "robustness_entry", "format_robustness",
           "robustness_files", "format_learning_curves", "format_estimates", "format_disturbance", "display_width",
           "format_scenario", "run_meta", "WIDTH"]

#: the terminal width every default table fits (``--wide``: the full layouts, wider)
WIDTH = 100


def display_width(text: str) -> int:
    """Columns ``text`` takes on a terminal: combining marks (the hat and dots of q̂̈) take none."""
    return sum(not unicodedata.combining(ch) for ch in text)


def _fit(text: str, width: int, right: bool = False) -> str:
    """``text`` padded (or cut, ending in …) to ``width`` display columns."""
    if display_width(text) > width:
        out = ""
        for ch in text:
            if display_width(out + ch) > width - 1:
                break
            out += ch
        text = out + "…"
    pad = " " * (width - display_width(text))
    return pad + text if right else text + pad


def _num(v: float | None, fmt: str = ".3f") -> str:
    return "n/a" if v is None else format(v, fmt)


def write_json(path: Path, obj: object) -> None:
    """One JSON file on its own, transactionally (:func:`pantilt_mj.output.files.atomic_write_json`, replaces)."""
    atomic_write_json(path, obj)


#: how the tables name compare.json's criteria (the paper's Tables 1-2 wording)
CRITERION_TEXT = {"worst_e_deg": "Absolute worst case error (deg)", "rms_e_deg": "RMS position error (deg)",
                  "rms_tau": "RMS control input (N·m)"}


#: short column heads of the criteria (the compact layout)
CRITERION_HEAD = {"worst_e_deg": "worst e°", "rms_e_deg": "RMS e°", "rms_tau": "RMS τ N·m"}


def format_tables(summary: dict, labels: dict[str, str], wide: bool = False) -> str:
    """One table per axis (the paper's Tables 1-2): a row per variant with its criteria and their ratios over the
    baseline, and the paper's two rows where compare.json carries them (``paper``, the paper's own experiment).
    Fits :data:`WIDTH` columns; ``wide``: the paper's layout, a column per variant."""
    if wide:
        return _format_tables_wide(summary, labels)
    names = list(summary["variants"])
    paper_rows = "paper" in summary and any(v.get("controller", "hybrid") == "hybrid"
                                            for v in summary["variants"].values())
    crit = list(summary["criteria"])
    base = summary.get("baseline", "no_afb")
    lw = min(30, max([18] + [display_width(labels.get(n, n)) for n in names]))
    heads = [CRITERION_HEAD.get(c, c) for c in crit] + [f"÷ {CRITERION_HEAD.get(c, c).split(' N')[0]}" for c in crit]
    lines = []
    for num, ax in enumerate(summary["axes"], start=1):
        lines.append(f"Table {num}. {ax.capitalize()} axis performance specification "
                     f"(÷: over {labels.get(base, base)})")
        lines.append("  " + _fit("variant", lw) + "".join(_fit(h, 11, right=True) for h in heads))
        for n in names:
            vals = [summary["variants"][n]["axes"][ax][c] for c in crit]
            r = summary["ratios"].get(n)
            rat = [None if r is None else r[ax][c] for c in crit] if n != base else None
            cells = [_num(v) for v in vals] + (["-"] * len(crit) if rat is None else [_num(v, ".2f") for v in rat])
            lines.append("  " + _fit(labels.get(n, n), lw) + "".join(_fit(c, 11, right=True) for c in cells))
        if paper_rows:
            p = summary["paper"][ax]
            for who, key in (("paper: with AFB", "afb"), ("paper: without AFB", "no_afb")):
                cells = [format(p[c][key], ".2f") for c in crit]
                cells += [format(p[c]["ratio"], ".2f") for c in crit] if key == "afb" else ["-"] * len(crit)
                lines.append("  " + _fit(who, lw) + "".join(_fit(c, 11, right=True) for c in cells))
        lines.append("")
    return "\n".join(lines)


def _format_tables_wide(summary: dict, labels: dict[str, str]) -> str:
    """The paper's layout: a column per variant, criteria as rows, then one ratio line per variant."""
    names = list(summary["variants"])
    # the paper's columns beside the paper's own variants only (the hybrid law, with or without AFB)
    paper_cols = "paper" in summary and any(v.get("controller", "hybrid") == "hybrid"
                                            for v in summary["variants"].values())
    crit = [(c, CRITERION_TEXT.get(c, c)) for c in summary["criteria"]]
    lines = []
    for num, ax in enumerate(summary["axes"], start=1):
        lines.append(f"Table {num}. {ax.capitalize()} axis performance specification")
        heads = [f"ours: {labels.get(n, n)}" for n in names] + (["paper: with AFB", "paper: without AFB"]
                                                                 if paper_cols else [])
        w = max(18, *(display_width(h) for h in heads))
        lines.append(f"  {'criterion':<34}" + "".join(_fit(h, w + 2, right=True) for h in heads))
        for key, text in crit:
            vals = [summary["variants"][n]["axes"][ax][key] for n in names]
            cells = [_num(v) for v in vals]
            if paper_cols:
                p = summary["paper"][ax][key]
                cells += [f"{p['afb']:.2f}", f"{p['no_afb']:.2f}"]
            lines.append(f"  {text:<34}" + "".join(f"{c:>{w + 2}}" for c in cells))
        base = summary.get("baseline", "no_afb")
        # the paper's ratio beside a hybrid-law variant over the hybrid law's no-AFB reading only
        paper_base = paper_cols and summary["variants"].get(base, {}).get("controller", "hybrid") == "hybrid"
        for n, per_axis in summary["ratios"].items():
            paper = paper_base and summary["variants"][n].get("controller", "hybrid") == "hybrid"
            parts = [f"{key} {'n/a' if per_axis[ax][key] is None else format(per_axis[ax][key], '.2f')}"
                     + (f" (paper {summary['paper'][ax][key]['ratio']:.2f})" if paper else "") for key, _ in crit]
            lines.append(f"  ratio {labels.get(n, n)} / {labels.get(base, base)}: " + ", ".join(parts))
        lines.append("")
    return "\n".join(lines)


def format_attribution(att: dict, wide: bool = False) -> str:
    """compare.json's ``attribution`` as a table: per piece and axis, ratios over the base and the piece's Δ.
    Fits :data:`WIDTH` columns with RMS e and RMS τ; ``wide``: every criterion."""
    import textwrap

    names = {"rms_e_deg": "RMS e", "worst_e_deg": "worst", "rms_tau": "RMS τ"}
    crit = att["criteria"] if wide else [c for c in att["criteria"] if c != "worst_e_deg"]

    def cells(d: dict | None) -> str:
        return "".join(f"{'n/a' if d is None or d[c] is None else format(d[c], '.2f'):>7}" for c in crit)

    def deltas(d: dict) -> str:
        return "".join(f"{'n/a' if d[c] is None else format(d[c], '+.2f'):>7}" for c in crit)

    group = "".join(f"{names[c]:>7}" for c in crit)
    gw = 7 * len(crit)
    pw = max([5] + [display_width(st["piece"]) for st in att["steps"]])
    if not wide:
        pw = min(pw, WIDTH - 12 - 4 * (gw + 1))
    head = (f"  {'piece':<{pw}}  {'axis':<4}  |{'added alone':^{gw}}|{'Δ added':^{gw}}|{'w/o it':^{gw}}|"
            f"{'Δ removed':^{gw}}|")
    text = (f"Attribution over {att['base']} (every figure a ratio over {att['base']}; full law: {att['full']}). "
            "'added alone': the piece added to a smaller law ('added_to', default the base); Δ added = added − "
            "added_to. 'w/o it': the full law less the piece; Δ removed = full − w/o it. Δ below 0: the piece "
            "lowers that figure (helps for e, costs less for τ).")
    lines = textwrap.wrap(text, 10_000 if wide else WIDTH, subsequent_indent="  ")
    lines += [head, f"  {'':<{pw}}  {'':<4}  |{group}|{group}|{group}|{group}|"]
    for st in att["steps"]:
        for i, (ax, a) in enumerate(st["axes"].items()):
            lead = _fit(st["piece"] if i == 0 else "", pw)
            lines.append(f"  {lead}  {ax:<4}  |{cells(a['added'])}|{deltas(a['delta_added'])}|"
                         f"{cells(a['removed'])}|{deltas(a['delta_removed'])}|")
    return "\n".join(lines)


def format_learning_curves(curves: dict[str, dict[str, list[float]]], labels: dict[str, str],
                           wide: bool = False) -> str:
    """RMS e per period (deg), a row per variant and axis: ``curves[variant][axis]`` = the per-period list.
    Fits :data:`WIDTH` columns: at most 8 periods shown, the first 5 and the last 3 (``wide``: all)."""
    n = max((len(c) for v in curves.values() for c in v.values()), default=0)
    if n == 0:
        return "Learning curves: the run is shorter than one period"
    shown = list(range(n)) if wide or n <= 8 else [0, 1, 2, 3, 4, n - 3, n - 2, n - 1]
    lw = 28
    heads = []
    for i, k in enumerate(shown):
        if i and k != shown[i - 1] + 1:
            heads.append("…")
        heads.append(f"p{k + 1}")
    lines = ["Learning curves: RMS e per period (deg); every period in compare.json"
             + ("" if len(shown) == n else f" ({n} periods)"),
             "  " + _fit("variant", lw) + "axis " + "".join(_fit(h, 7 if h != "…" else 2, right=True) for h in heads)]
    for name, per_axis in curves.items():
        for ax, c in per_axis.items():
            cells = []
            for i, k in enumerate(shown):
                if i and k != shown[i - 1] + 1:
                    cells.append(_fit("…", 2, right=True))
                cells.append(_fit("" if k >= len(c) else f"{c[k]:.3f}", 7, right=True))
            lines.append("  " + _fit(labels.get(name, name), lw - 1) + f" {ax:<4} " + "".join(cells))
    return "\n".join(lines)


def format_estimates(rows: dict[str, dict[str, dict]], labels: dict[str, str]) -> str:
    """The adaptive estimates Ĵ (kg·m²) and F̂s (N·m) per variant and axis, with the plant's true values:
    ``rows[variant][axis]`` holds ``J_hat``, ``Fs_hat``, ``J_true``, ``Fs_true`` (a missing estimate: n/a)."""
    axes = list(next(iter(rows.values()))) if rows else []
    first = next(iter(rows.values()), {})
    truth = "; ".join(f"{a} J {first[a]['J_true']:g}, Fs {first[a]['Fs_true']:g}" for a in axes)
    lw = 36
    lines = [f"Adaptive estimates Ĵ (kg·m²) and F̂s (N·m) at the end (true: {truth})",
             "  " + _fit("variant", lw) + "".join(_fit(f"{a} {q}", 11, right=True) for a in axes for q in ("Ĵ", "F̂s"))]
    for name, per_axis in rows.items():
        cells = [_num(per_axis[a][k]) for a in axes for k in ("J_hat", "Fs_hat")]
        lines.append("  " + _fit(labels.get(name, name), lw) + "".join(_fit(c, 11, right=True) for c in cells))
    return "\n".join(lines)


def format_disturbance(rows: dict[str, dict[str, dict]], labels: dict[str, str]) -> str:
    """What the torque disturbance alone did, per variant and axis: ``rows[variant][axis]`` is the metrics'
    ``disturbance`` block (RMS and worst Δe in deg, RMS Δτ in N·m; the run less its undisturbed twin)."""
    axes = list(next(iter(rows.values()))) if rows else []
    lw, cw = 32, 11  # 2 + 32 + 6 × 11 = 100 columns; a cell is one wider than its longest header, "tilt RMS e"
    lines = ["Disturbance alone, the run less its undisturbed twin: RMS and worst Δe (deg), RMS Δτ (N·m)",
             "  " + _fit("variant", lw) + "".join(_fit(f"{a} {q}", cw, right=True) for a in axes
                                                  for q in ("RMS e", "worst", "RMS τ"))]
    for name, per_axis in rows.items():
        cells = [_num(per_axis[a][k], ".4f" if k != "rms_tau" else ".3f") for a in axes
                 for k in ("rms_e_deg", "worst_e_deg", "rms_tau")]
        lines.append("  " + _fit(labels.get(name, name), lw) + "".join(_fit(c, cw, right=True) for c in cells))
    return "\n".join(lines)


_ROB_COLS = [("pan", "worst_e_deg", "pan worst |e|°"), ("pan", "rms_e_deg", "pan RMS e°"), ("pan", "rms_tau", "pan RMS τ"),
             ("tilt", "worst_e_deg", "tilt worst |e|°"), ("tilt", "rms_e_deg", "tilt RMS e°"),
             ("tilt", "rms_tau", "tilt RMS τ")]
# whole-run figures of where the torque goes (metrics.py): printed after the criteria, no ratio rows
_ROB_EXTRA = [(ax, c, f"{ax} {h}") for ax in ("pan", "tilt")
              for c, h in (("chatter_tau", "chatter τ"), ("tau_peak_hz", "τ peak Hz"), ("J_hat_min", "Ĵ min"),
                           ("J_hat_max", "Ĵ max"))]
# what the torque disturbance alone did (metrics ``axes.<ax>.disturbance``, paired with the undisturbed twin)
_ROB_DIST = [(ax, c, f"{ax} dist {h}") for ax in ("pan", "tilt")
             for c, h in (("rms_e_deg", "RMS e°"), ("worst_e_deg", "worst°"), ("rms_tau", "RMS τ"))]


def _ratio_keys() -> list[str]:
    """The robustness columns that get a ratio row: the criteria from the first event on and the disturbance's."""
    return [f"{ax}_{c}" for ax, c, _ in _ROB_COLS] + [f"dist_{ax}_{c}" for ax, c, _ in _ROB_DIST]


def robustness_entry(sc: object, summary: dict, interrupted: bool = False) -> dict:
    """One scenario's row group of the robustness table (JSON-ready): every variant, and each over no-AFB."""
    variants = {}
    for name, m in summary["variants"].items():
        variants[name] = {
            "label": m["label"], "afb": m["afb"], "status": m["status"], "t_end": m["t_end"], "reason": m["reason"],
            "expected_status": sc.expect.status_for(name),  # type: ignore[attr-defined]
            **{f"{ax}_{c}": m["from_first_event"]["axes"][ax][c] for ax, c, _ in _ROB_COLS},
            **{f"whole_{ax}_{c}": m["axes"][ax][c] for ax, c, _ in _ROB_COLS},
            **{f"whole_{ax}_{c}": m["axes"][ax].get(c) for ax, c, _ in _ROB_EXTRA},
            **{f"dist_{ax}_{c}": m["axes"][ax].get("disturbance", {}).get(c) for ax, c, _ in _ROB_DIST},
        }
    # every other variant over no-AFB; None unless both runs completed
    ratios: dict[str, dict | None] = {}
    base = summary.get("baseline", "no_afb")
    b = variants.get(base)
    for name, a in variants.items():
        if b is None or name == base:
            continue
        ratios[name] = None
        if a["status"] == b["status"] == "completed":
            ratios[name] = {k: (None if a[k] is None or not b[k] else a[k] / b[k]) for k in _ratio_keys()}
    checks = summary.get("checks")
    return {
        "scenario": sc.name, "file": str(sc.path), "description": sc.description,  # type: ignore[attr-defined]
        "events": len(sc.events),  # type: ignore[attr-defined]
        "t_from": min((e.start for e in sc.events), default=0.0),  # type: ignore[attr-defined]
        "status": "interrupted" if interrupted else "finished",
        "variants": variants, "baseline": base, "ratios_over_no_afb": ratios,  # (the key's name kept: over baseline)
        "checks_passed": None if checks is None else all(c["passed"] for c in checks),
    }


_ROB_SHORT = [("pan", "rms_e_deg", "e° pan"), ("tilt", "rms_e_deg", "e° tilt"), ("pan", "rms_tau", "τ pan"),
              ("tilt", "rms_tau", "τ tilt")]


def format_robustness(entries: list[dict], wide: bool = False) -> str:
    """The robustness table: scenario × variant × (RMS e and RMS τ per axis, status), with ratios over the baseline.
    Fits :data:`WIDTH` columns; ``wide``: worst case, chatter, τ peak and Ĵ range too (robustness.csv has all)."""
    if wide:
        return _format_robustness_wide(entries)

    def status(v: dict) -> str:
        if v["status"] == "completed":
            return ""
        mark = "†" if v["status"] == v["expected_status"] == "diverged" else ""
        return f"{v['status']}{mark} {v['t_end']:.3g}s"

    sw = min(22, max([8] + [len(e["scenario"]) for e in entries]))
    vw = min(15, max([7] + [len(v) + 2 for e in entries for v in e["variants"]]))
    head = "  ".join([_fit("scenario", sw), _fit("from s", 6, right=True), _fit("variant", vw)]) \
        + "".join(_fit(h, 9, right=True) for _, _, h in _ROB_SHORT) + "  status"
    lines = ["Robustness: RMS e (deg, q_d − q) and RMS τ (N·m) per axis from the scenario's first event on.",
             "'÷ V': V over the scenario's baseline (below 1: V better). † as the scenario expects. --wide or",
             "robustness.csv: every column.",
             head, "-" * display_width(head)]
    for e in entries:
        first = True
        for name, v in e["variants"].items():
            lead = [_fit(e["scenario"] if first else "", sw), _fit(f"{e['t_from']:.2f}" if first else "", 6, right=True)]
            lines.append("  ".join([*lead, _fit(name, vw)])
                         + "".join(_fit(_num(v[f"{ax}_{c}"]), 9, right=True) for ax, c, _ in _ROB_SHORT)
                         + ("  " + status(v) if status(v) else ""))
            first = False
        for name, r in e["ratios_over_no_afb"].items():
            lines.append("  ".join([" " * sw, " " * 6, _fit("÷ " + name, vw)])
                         + "".join(_fit(_num((r or {}).get(f"{ax}_{c}")), 9, right=True) for ax, c, _ in _ROB_SHORT))
    return "\n".join(lines)


def _format_robustness_wide(entries: list[dict]) -> str:
    """Every column of the robustness table (worst and RMS e per axis, RMS τ, chatter, τ peak, Ĵ range, status)."""
    def cell(v: object) -> str:
        return "n/a" if v is None else f"{v:.3f}"

    sw = max([8] + [len(e["scenario"]) for e in entries])
    vw = max([7] + [len(v) for e in entries for v in e["variants"]])
    head = (f"{'scenario':<{sw}}  {'from s':>6}  {'variant':<{vw}}" + "".join(f"{h:>16}" for _, _, h in _ROB_COLS)
            + "".join(f"{h:>15}" for _, _, h in _ROB_EXTRA) + "".join(f"{h:>18}" for _, _, h in _ROB_DIST)
            + "  status")
    lines = ["Robustness: worst-case |e| and RMS e (deg, true error q_d − q) and RMS τ (N·m) per axis, from the "
             "scenario's first event on ('from s'; 0 without events).",
             "Whole run: chatter τ = RMS τ above 3 Hz (N·m), τ peak Hz = its largest line, Ĵ min / max (kg·m²).",
             "dist: what the torque disturbance alone did, the run less its undisturbed twin (RMS and worst Δe, "
             "deg; RMS Δτ, N·m; n/a without torque events).",
             "'÷ V' rows: variant V / the scenario's compare.baseline (no_afb unless set; below 1: V better than the "
             "baseline; n/a unless both runs completed).",
             head, "-" * len(head)]
    for e in entries:
        first = True
        for name, v in e["variants"].items():
            st = v["status"]
            if st != "completed":
                st += f" at {v['t_end']:.3f} s" + (f" ({v['reason']})" if v["reason"] else "")
            if v["status"] == v["expected_status"] == "diverged":
                st += ", as expected"
            lead = f"{e['scenario']:<{sw}}  {e['t_from']:>6.2f}" if first else f"{'':<{sw}}  {'':>6}"
            lines.append(f"{lead}  {name:<{vw}}" + "".join(f"{cell(v[f'{ax}_{c}']):>16}" for ax, c, _ in _ROB_COLS)
                         + "".join(f"{cell(v.get(f'whole_{ax}_{c}')):>15}" for ax, c, _ in _ROB_EXTRA)
                         + "".join(f"{cell(v.get(f'dist_{ax}_{c}')):>18}" for ax, c, _ in _ROB_DIST) + f"  {st}")
            first = False
        for name, r in e["ratios_over_no_afb"].items():
            lines.append(f"{'':<{sw}}  {'':>6}  {'÷ ' + name:<{vw}}"
                         + "".join(f"{cell((r or {}).get(f'{ax}_{c}')):>16}" for ax, c, _ in _ROB_COLS)
                         + " " * (15 * len(_ROB_EXTRA))
                         + "".join(f"{cell((r or {}).get(f'dist_{ax}_{c}')):>18}" for ax, c, _ in _ROB_DIST))
    return "\n".join(lines)


def robustness_files(entries: list[dict]) -> dict[str, str]:
    """The texts of robustness.csv (one row per scenario and variant, plus ratio rows) and robustness.json."""
    import csv
    import io

    keys = [f"{ax}_{c}" for ax, c, _ in _ROB_COLS]
    whole = [f"whole_{k}" for k in keys] + [f"whole_{ax}_{c}" for ax, c, _ in _ROB_EXTRA]
    dist = [f"dist_{ax}_{c}" for ax, c, _ in _ROB_DIST]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["scenario", "variant", "label", "afb", "status", "t_end", "reason", "t_from", *keys, *whole, *dist])
    for e in entries:
        for name, v in e["variants"].items():
            w.writerow([e["scenario"], name, v["label"], v["afb"], v["status"], v["t_end"], v["reason"], e["t_from"],
                        *("" if v.get(k) is None else v[k] for k in keys + whole + dist)])
        for name, r in e["ratios_over_no_afb"].items():
            if r is not None:
                b = e.get("baseline", "no_afb")
                w.writerow([e["scenario"], f"{name}/{b}", f"ratio {name} / {b}", "", "", "", "", e["t_from"],
                            *("" if r[k] is None else r[k] for k in keys)] + [""] * len(whole)
                           + ["" if r[k] is None else r[k] for k in dist])
    cols = {k: f"{h}, from t_from" for k, (_, _, h) in zip(keys, _ROB_COLS)}
    cols.update({f"whole_{k}": f"{h}, whole run" for k, (_, _, h) in zip(keys, _ROB_COLS)})
    cols.update({f"whole_{ax}_{c}": f"{h}, whole run" for ax, c, h in _ROB_EXTRA})
    cols.update({f"dist_{ax}_{c}": f"{h}, run less its undisturbed twin" for ax, c, h in _ROB_DIST})
    return {"robustness.csv": buf.getvalue(),
            "robustness.json": json.dumps({"columns": cols, "scenarios": entries}, indent=2, allow_nan=False) + "\n"}


def run_meta(sc: object, variant: str, seed: int | None = None) -> dict[str, object]:
    """What a recording and a record file say of their run: scenario (name, file, text), variant(s), seed (None:
    the scenario's)."""
    return {"scenario": sc.name, "scenario_file": str(sc.path), "scenario_text": sc.text,  # type: ignore[attr-defined]
            "variant": variant, "seed": sc.simulation.seed if seed is None else seed}  # type: ignore[attr-defined]


def format_scenario(sc: object, summary: dict, metrics: dict[str, dict], wide: bool = False) -> str:
    """``compare``'s report of one scenario (what it prints): its heading, Tables 1-2, the attribution, the
    learning curves, the adaptive estimates and the disturbance table. ``metrics``: variant → its metrics.json."""
    labels = {k: (v.label or k) for k, v in sc.variants.items()}  # type: ignore[attr-defined]
    head = f"{sc.name}: {sc.description}" if sc.description else sc.name  # type: ignore[attr-defined]
    parts = ["\n" + (head if wide else "\n".join(textwrap.wrap(head, WIDTH))) + "\n", format_tables(summary, labels, wide)]
    if "attribution" in summary:
        parts.append(format_attribution(summary["attribution"], wide) + "\n")
    curves = {name: {ax: m["axes"][ax]["rms_e_deg_per_period"] for ax in m["axes"]} for name, m in metrics.items()}
    parts.append(format_learning_curves(curves, labels, wide) + "\n")
    estimates = {name: m["axes"] for name, m in metrics.items()
                 if m.get("controller", "hybrid") in ("hybrid", "adaptive")}  # kinds with adaptive estimates
    if estimates:
        parts.append(format_estimates(estimates, labels))
    disturbance = {name: {ax: a["disturbance"] for ax, a in m["axes"].items()} for name, m in metrics.items()
                   if all("disturbance" in a for a in m["axes"].values())}  # runs with torque events
    if disturbance:
        parts.append("\n" + format_disturbance(disturbance, labels))
    return "\n".join(parts)
