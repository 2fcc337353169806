"""The flow-curve bench of the full model (explorer.physics.transient.flowcurve): flow gain
against eq (5), hysteresis and threshold of a synthetic loop, the Bouc-Wen hysteresis."""

from __future__ import annotations

import math

import numpy as np
import pytest

from explorer.physics.transient import simulate
from explorer.physics.transient.flowcurve import flow_curve, load_flow, triangle_test


def test_flow_gain_at_mid_stroke_is_eq5(system):
    """C_D b sqrt((p_P - p_T)/rho0), eq (5) with A and B joined, from the slow triangle."""
    test = triangle_test(1e-3, 0.4)
    r = simulate(system, test)
    h = r.history()
    fc = flow_curve(r.t, h["X_ref"], h["X"], system, test)
    op, oil = system.operating_point, system.oil
    k = 0.7 * system.main_stage.slot_width * math.sqrt((op.supply_pressure - op.tank_pressure) / oil.density)
    assert fc.flow_gain_mid == pytest.approx(k, rel=0.03)
    assert fc.rated_flow == pytest.approx(65.8 / 6e4, rel=0.01)  # docs/model.md: Q_max = 65.8 L/min
    assert fc.symmetry_pct < 1.0


class _Sys:
    """Just what load_flow needs, for a synthetic loop."""

    def __init__(self, system):
        self.main_stage, self.operating_point, self.oil, self.pilot = (
            system.main_stage,
            system.operating_point,
            system.oil,
            system.pilot,
        )


def test_hysteresis_of_a_synthetic_loop_is_its_shift(system):
    """Branches shifted by +-20 um in command: hysteresis 4 % of a 1 mm rated command; the spool
    lags a reversal by 20 um: threshold 2 %."""
    test = triangle_test(1e-3, 1.0)
    t = np.linspace(0.0, test.duration, 300001)
    cmd = test(t)
    rate = np.gradient(cmd, t)
    X = cmd - 20e-6 * np.sign(rate)
    X[t < 0.1] = np.maximum(cmd[t < 0.1] - 20e-6, 0.0)
    fc = flow_curve(t, cmd, X, _Sys(system), test)
    assert fc.hysteresis_pct == pytest.approx(4.0, abs=0.05)
    assert fc.threshold_pct == pytest.approx(2.1, abs=0.15)  # 20 um lag + the 1 um band
    assert fc.linearity_pct < 2.5 and fc.symmetry_pct < 0.1


@pytest.mark.parametrize("sweep", [0.2])
def test_flow_curve_hysteresis_bouc_wen_adds_and_slower_sweeps_shrink_it(system, sweep):
    """Measured, not the issue's "near zero with hysteresis off": the paper's gains leave a
    following lag through the preloaded valves' dead band that dominates the loop; the Bouc-Wen
    hysteresis adds to it, and a slower sweep shrinks it."""
    out = {}
    for hyst, sw in ((True, sweep), (False, sweep), (True, 4 * sweep)):
        s = system.with_(pilot__hysteresis=hyst)
        test = triangle_test(1e-3, sw)
        r = simulate(s, test)
        h = r.history()
        out[(hyst, sw)] = flow_curve(r.t, h["X_ref"], h["X"], s, test).hysteresis_pct
    assert out[(True, sweep)] > out[(False, sweep)] > 0
    assert out[(True, 4 * sweep)] < out[(True, sweep)]


def test_load_flow_is_signed_and_zero_at_null(system):
    q = load_flow(np.array([-1e-3, 0.0, 1e-3]), system)
    assert q[1] == 0.0 and q[0] == pytest.approx(-q[2])
