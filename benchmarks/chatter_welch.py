"""The chatter figures of a 600 s paper run (afb), exact and by Welch's method (run by hand:
python benchmarks/chatter_welch.py): the same record through both estimates (docs/long-runs.md)."""
import math, numpy as np
from pantilt_mj.runner import run_variant
from pantilt_mj.scenario.schema import load_scenario
from pantilt_mj.sim.metrics import MetricsStream, compute_metrics
sc = load_scenario("scenarios/paper.toml")
rec = run_variant(sc, "afb", duration=600.0).record
ex = compute_metrics(rec, 2 * math.pi, np.ones(2), np.ones(2), np.full(2, 40.0))
st = MetricsStream(2, 1e-3, 2 * math.pi, np.full(2, 40.0), exact_chatter_ticks=1000); st(rec)
w = st.metrics(np.ones(2), np.ones(2))
for ax in ("pan", "tilt"):
    print(ax, "chatter exact", ex["axes"][ax]["chatter_tau"], "welch", w["axes"][ax]["chatter_tau"],
          "peak exact", ex["axes"][ax]["tau_peak_hz"], "welch", w["axes"][ax]["tau_peak_hz"])
