"""Cyclic step tests of the full model (issue 10, items 3-4): properties that follow from its
equations over repeated steps and after a sine."""

import math

import pytest

from explorer.physics.transient import SineTest, StepTest, simulate

# ---- the full model --------------------------------------------------------------------------


def test_first_repeat_is_the_single_step(system):
    """The first of three repeats is the same run as a single step (the demand is the same up
    to the first return): its metrics equal the single step's (0.5 % : the adaptive steps
    differ after the later breaks)."""
    one = simulate(system, StepTest(0.3e-3, repeats=1)).metrics
    three = simulate(system, StepTest(0.3e-3, repeats=3)).metrics
    for k in ("rise_time_ms", "overshoot_pct", "steady_state_error_um", "x_hold_r_um"):
        assert three[f"{k}_first"] == pytest.approx(one[k], rel=0.005, abs=1e-3), k


def test_repeats_leave_the_virgin_state(system):
    """Issue 10: on the second repeat the 0.3 mm rise time of the paper's design falls from
    10.9 to 5.8 ms: the hysteresis remnant (eq 24) left by the first cycle lowers the force
    the integrator must build to lift the valve. The default test (3 repeats) reports the last."""
    m = simulate(system, StepTest(0.3e-3)).metrics
    assert m["rise_time_ms_first"] == pytest.approx(10.9, abs=0.2)
    assert m["rise_time_ms"] < 0.6 * m["rise_time_ms_first"]
    assert m["rise_time_ms_worst"] == m["rise_time_ms_first"]


def test_paper_design_hunts_at_0p7mm_and_fails_to_settle(system):
    """The error split hunts at a held 0.7 mm: a sustained limit cycle of about 45 um peak to
    peak near 270 Hz, so the 2 % band is never held to the end of the hold."""
    m = simulate(system, StepTest(0.7e-3)).metrics
    assert m["hunting"] is True
    assert 30 < m["hunting_amplitude_um"] < 60
    assert 200 < m["hunting_frequency_Hz"] < 350
    assert math.isnan(m["settling_time_ms"])


def test_null_leakage_after_a_sine(system):
    """Every test ends with a return to zero, the sine too: after the paper's 1 mm sines at 50
    and 100 Hz the valves reseat (eq 20) and leak the seated flow of eqs (11), (14), (16)
    again (2 %), the spool at rest within 2 um."""
    q_seated = system.null_leakage_analytic() * 6e4
    for f in (50.0, 100.0):
        m = simulate(system, SineTest(f)).metrics
        assert m["q_null_lpm"] == pytest.approx(q_seated, rel=0.02)
        assert m["X_null_ripple_um"] < 2.5 and abs(m["X_null_um"]) < 2.0
        assert m["x_null_l_um"] == 0.0 and m["x_null_r_um"] == 0.0
