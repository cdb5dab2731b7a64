"""The library's metrics, every scenario and variant, both engines: a regression net.

``python tests/golden/metrics.py --duration 2 > tests/golden/library_2s.json`` regenerates the
file that ``tests/test_golden.py`` compares against. Regenerate it only in a commit whose
message says which change moved the numbers and why; a refactor must leave it bit-identical.
A full-length comparison (``--duration full``) is run by hand before and after a restructuring.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SCALARS = ("rms_e_deg", "worst_e_deg", "rms_tau", "chatter_tau")


def _number(x: object) -> object:
    if isinstance(x, float) and not math.isfinite(x):
        return repr(x)
    return x


def _flatten(prefix: str, obj: object, out: dict[str, object]) -> None:
    if isinstance(obj, dict):
        for k, v in obj.items():
            _flatten(f"{prefix}.{k}" if prefix else str(k), v, out)
    elif isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            _flatten(f"{prefix}.{i}", v, out)
    elif isinstance(obj, (int, float, str, bool)) or obj is None:
        out[prefix] = _number(obj)


def library_metrics(duration: float | None, engines: tuple[str, ...] = ("compiled", "python"),
                    scenarios: tuple[str, ...] | None = None) -> dict:
    """``{scenario: {engine: {variant: {flat metric: value}}}}`` for every shipped scenario (or those named)."""
    from pantilt_mj.runner import run_variant
    from pantilt_mj.scenario.schema import load_scenario

    out: dict[str, dict] = {}
    for path in sorted((ROOT / "scenarios").glob("*.toml")):
        if scenarios is not None and path.stem not in scenarios:
            continue
        sc = load_scenario(path)
        per_engine: dict[str, dict] = {}
        for engine in engines:
            s = sc.model_copy(update={"simulation": sc.simulation.model_copy(update={"engine": engine})})
            per_variant = {}
            for v in s.variants:
                m = run_variant(s, v, duration=duration).metrics
                flat: dict[str, object] = {}
                keep = {k: m[k] for k in ("status", "axes", "t_end") if k in m}
                _flatten("", keep, flat)
                per_variant[v] = flat
            per_engine[engine] = per_variant
        out[path.stem] = per_engine
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", default="2", help="simulated seconds per run, or 'full'")
    ap.add_argument("--engines", default="compiled,python")
    a = ap.parse_args()
    d = None if a.duration == "full" else float(a.duration)
    json.dump(library_metrics(d, tuple(a.engines.split(","))), sys.stdout, indent=1, sort_keys=True)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
