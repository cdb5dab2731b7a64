"""linear's period-to-period growth with the learning memory closed, against frozen-Ĵ nonlinear runs.

The printed law with Ĵ frozen at 0.36 (J + D_11) on pan (0 on tilt), 5 periods: period_growth predicts
the least-damped mode's growth per period; the measured pan chatter (RMS τ above 3 Hz) per period over
periods 2-5 grows where it predicts growth (no leak: measured 1.19 per period against a predicted 1.38)
and does not where it predicts decay (memory_leak 0.35, predicted 0.90: the memory forgets faster than the
loop hands the mode back, and the chatter stays at the 0.58 N·m floor that friction's sign steps and the
within-period loop leave; measured 1.006 per period).
"""
import numpy as np
import pytest

from pantilt_mj.analysis import linear
from test_linear import _chatter, _frozen_run, paper  # noqa: F401 - tests/ is on sys.path; paper: the fixture

PERIOD_TICKS = int(round(2 * np.pi / 1e-3))


@pytest.mark.slow
@pytest.mark.parametrize("leak", [0.0, 0.35])
def test_growth_per_period_where_predicted(paper, leak):
    sc = paper.model_copy(deep=True)
    sc.path = paper.path
    sc.controller.memory_leak = leak
    ax = linear.axis_loops(sc, "afb", 0.0)[0]
    J = 0.36 * ax.M
    predicted = linear.period_growth(ax, J)["per_period"]
    tau = _frozen_run(sc, J, 0.0, 5 * 2 * np.pi, memory_leak=leak).record["tau"][:, 0]
    per_period = [_chatter(tau[i * PERIOD_TICKS:(i + 1) * PERIOD_TICKS], 1e-3, 0.0) for i in range(1, 5)]
    measured = (per_period[-1] / per_period[0]) ** (1 / 3)  # mean growth per period over 4 periods
    if predicted > 1.0:
        assert 1.05 < measured <= predicted, (measured, predicted, per_period)
    else:  # the memory's mode decays into the floor friction's sign steps and the within-period loop set
        assert measured < 1.02, (measured, predicted, per_period)
    assert (predicted > 1.0) == (leak == 0.0), predicted  # the two cases are what the test is about
