"""The internal-leakage bench of the full model (explorer.physics.transient.leakage)."""

from __future__ import annotations

import numpy as np
import pytest

from explorer.physics.transient import simulate
from explorer.physics.transient.flowcurve import hold_test
from explorer.physics.transient.leakage import main_stage_leakage, quiescent_flow


def test_main_stage_leakage_falls_off_null_as_one_over_overlap(system):
    q = main_stage_leakage(np.array([0.0, 1e-4, 2e-4]), system)
    assert q[0] > q[1] > q[2]
    assert q[1] / q[2] == pytest.approx(2.0)


def test_quiescent_flow_of_a_hold_is_the_mean_of_the_window(system):
    test = hold_test(5e-4)
    r = simulate(system, test)
    q = quiescent_flow(r.t, r.history(), system, test.duration)
    assert q["X"] == pytest.approx(5e-4, rel=0.05)
    assert q["total"] == pytest.approx(q["pilot"] + q["main"])
