"""Reports from finished runs: JSON files, Tables 1-2 as text, the robustness table (text, CSV, JSON).

Formatting only; the numbers come from :mod:`pantilt_mj.sim.metrics` and
:mod:`pantilt_mj.runner`, and the files are written by the CLI through
:class:`pantilt_mj.output.files.Outputs` (staged, renamed into place together).
"""

from __future__ import annotations

import json
import unicodedata
from pathlib import Path

from .files import atomic_write_json

__all__ = ["write_json", "format_tables", "format_attribution", "robustness_entry", "format_robustness",
           "robustness_files"]


def write_json(path: Path, obj: object) -> None:
    """One JSON file on its own, transactionally (:func:`pantilt_mj.output.files.atomic_write_json`, replaces)."""
    atomic_write_json(path, obj)


#: how the tables name compare.json's criteria (the paper's Tables 1-2 wording)
CRITERION_TEXT = {"worst_e_deg": "Absolute worst case error (deg)", "rms_e_deg": "RMS position error (deg)",
                  "rms_tau": "RMS control input (N·m)"}


def format_tables(summary: dict, labels: dict[str, str]) -> str:
    """One table per axis in the layout of the paper's Tables 1-2: our variants, the summary's criteria, ratios,
    and the paper's two columns where compare.json carries them (``paper``, the paper's own experiment)."""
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
        w = max(18, *(len(h) for h in heads))
        lines.append(f"  {'criterion':<34}" + "".join(f"{h:>{w + 2}}" for h in heads))
        for key, text in crit:
            vals = [summary["variants"][n]["axes"][ax][key] for n in names]
            cells = [("n/a" if v is None else f"{v:.3f}") for v in vals]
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


def format_attribution(att: dict) -> str:
    """compare.json's ``attribution`` as a table: per piece and axis, ratios over the base and the piece's Δ."""
    names = {"rms_e_deg": "RMS e", "worst_e_deg": "worst", "rms_tau": "RMS τ"}
    crit = att["criteria"]

    def cells(d: dict | None) -> str:
        return "".join(f"{'n/a' if d is None or d[c] is None else format(d[c], '.2f'):>7}" for c in crit)

    def deltas(d: dict) -> str:
        return "".join(f"{'n/a' if d[c] is None else format(d[c], '+.2f'):>7}" for c in crit)

    def width(text: str) -> int:  # combining marks (the hat and dots of q̂̈) take no column
        return sum(not unicodedata.combining(ch) for ch in text)

    group = "".join(f"{names[c]:>7}" for c in crit)
    pw = max([5] + [width(st["piece"]) for st in att["steps"]])
    head = (f"  {'piece':<{pw}}  {'axis':<4}  |{'added alone':^21}|{'Δ added':^21}|{'full without it':^21}|"
            f"{'Δ removed':^21}|")
    lines = [f"Attribution over {att['base']} (every figure a ratio over {att['base']}; full law: {att['full']}).",
             "  'added alone': the piece added to a smaller law ('added_to', default the base); Δ added = added −"
             " added_to.",
             "  'full without it': the full law less the piece; Δ removed = full − full without it. Δ below 0:"
             " the piece lowers that figure (helps for e, costs less for τ).",
             head, f"  {'':<{pw}}  {'':<4}  |{group}|{group}|{group}|{group}|"]
    for st in att["steps"]:
        for i, (ax, a) in enumerate(st["axes"].items()):
            lead = st["piece"] if i == 0 else ""
            lead += " " * (pw - width(lead))
            lines.append(f"  {lead}  {ax:<4}  |{cells(a['added'])}|{deltas(a['delta_added'])}|"
                         f"{cells(a['removed'])}|{deltas(a['delta_removed'])}|")
    return "\n".join(lines)


_ROB_COLS = [("pan", "worst_e_deg", "pan worst |e|°"), ("pan", "rms_e_deg", "pan RMS e°"), ("pan", "rms_tau", "pan RMS τ"),
             ("tilt", "worst_e_deg", "tilt worst |e|°"), ("tilt", "rms_e_deg", "tilt RMS e°"),
             ("tilt", "rms_tau", "tilt RMS τ")]
# whole-run figures of where the torque goes (metrics.py): printed after the criteria, no ratio rows
_ROB_EXTRA = [(ax, c, f"{ax} {h}") for ax in ("pan", "tilt")
              for c, h in (("chatter_tau", "chatter τ"), ("tau_peak_hz", "τ peak Hz"), ("J_hat_min", "Ĵ min"),
                           ("J_hat_max", "Ĵ max"))]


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
            ratios[name] = {f"{ax}_{c}": (None if a[f"{ax}_{c}"] is None or not b[f"{ax}_{c}"]
                                          else a[f"{ax}_{c}"] / b[f"{ax}_{c}"]) for ax, c, _ in _ROB_COLS}
    checks = summary.get("checks")
    return {
        "scenario": sc.name, "file": str(sc.path), "description": sc.description,  # type: ignore[attr-defined]
        "events": len(sc.events),  # type: ignore[attr-defined]
        "t_from": min((e.start for e in sc.events), default=0.0),  # type: ignore[attr-defined]
        "status": "interrupted" if interrupted else "finished",
        "variants": variants, "baseline": base, "ratios_over_no_afb": ratios,  # (the key's name kept: over baseline)
        "checks_passed": None if checks is None else all(c["passed"] for c in checks),
    }


def format_robustness(entries: list[dict]) -> str:
    """The robustness table: scenario × variant × (worst and RMS e per axis, RMS τ, status), with ratios to no-AFB."""
    def cell(v: object) -> str:
        return "n/a" if v is None else f"{v:.3f}"

    sw = max([8] + [len(e["scenario"]) for e in entries])
    vw = max([7] + [len(v) for e in entries for v in e["variants"]])
    head = (f"{'scenario':<{sw}}  {'from s':>6}  {'variant':<{vw}}" + "".join(f"{h:>16}" for _, _, h in _ROB_COLS)
            + "".join(f"{h:>15}" for _, _, h in _ROB_EXTRA) + "  status")
    lines = ["Robustness: worst-case |e| and RMS e (deg, true error q_d − q) and RMS τ (N·m) per axis, from the "
             "scenario's first event on ('from s'; 0 without events).",
             "Whole run: chatter τ = RMS τ above 3 Hz (N·m), τ peak Hz = its largest line, Ĵ min / max (kg·m²).",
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
                         + "".join(f"{cell(v.get(f'whole_{ax}_{c}')):>15}" for ax, c, _ in _ROB_EXTRA) + f"  {st}")
            first = False
        for name, r in e["ratios_over_no_afb"].items():
            lines.append(f"{'':<{sw}}  {'':>6}  {'÷ ' + name:<{vw}}"
                         + "".join(f"{cell((r or {}).get(f'{ax}_{c}')):>16}" for ax, c, _ in _ROB_COLS))
    return "\n".join(lines)


def robustness_files(entries: list[dict]) -> dict[str, str]:
    """The texts of robustness.csv (one row per scenario and variant, plus ratio rows) and robustness.json."""
    import csv
    import io

    keys = [f"{ax}_{c}" for ax, c, _ in _ROB_COLS]
    whole = [f"whole_{k}" for k in keys] + [f"whole_{ax}_{c}" for ax, c, _ in _ROB_EXTRA]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["scenario", "variant", "label", "afb", "status", "t_end", "reason", "t_from", *keys, *whole])
    for e in entries:
        for name, v in e["variants"].items():
            w.writerow([e["scenario"], name, v["label"], v["afb"], v["status"], v["t_end"], v["reason"], e["t_from"],
                        *("" if v.get(k) is None else v[k] for k in keys + whole)])
        for name, r in e["ratios_over_no_afb"].items():
            if r is not None:
                b = e.get("baseline", "no_afb")
                w.writerow([e["scenario"], f"{name}/{b}", f"ratio {name} / {b}", "", "", "", "", e["t_from"],
                            *("" if r[k] is None else r[k] for k in keys)] + [""] * len(whole))
    cols = {k: f"{h}, from t_from" for k, (_, _, h) in zip(keys, _ROB_COLS)}
    cols.update({f"whole_{k}": f"{h}, whole run" for k, (_, _, h) in zip(keys, _ROB_COLS)})
    cols.update({f"whole_{ax}_{c}": f"{h}, whole run" for ax, c, h in _ROB_EXTRA})
    return {"robustness.csv": buf.getvalue(),
            "robustness.json": json.dumps({"columns": cols, "scenarios": entries}, indent=2, allow_nan=False) + "\n"}
