"""Cyclic step tests, hold behaviour metrics, null leakage after every test and the threshold
(issue 10, items 3-4): metric definitions on signals whose answer is known in closed form,
then properties of the full model that follow from its equations.
"""

import math

import numpy as np
import pytest

from explorer.physics.transient import SineTest, StepTest, simulate, threshold
from explorer.physics.transient.metrics import WORST, limit_cycle, sine_metrics, step_metrics
from explorer.physics.transient.paper import paper_system


@pytest.fixture(scope="module")
def system():
    return paper_system()


# ---- the limit-cycle detector on known signals ------------------------------------------------


def test_limit_cycle_of_a_sustained_sine():
    """A 300 Hz sine of 40 um peak to peak on a 0.7 mm hold: hunting, 40 um, 300 Hz."""
    t = np.linspace(0.0, 10e-3, 1001)
    y = 0.7e-3 + 20e-6 * np.sin(2 * math.pi * 300 * t + 0.3)
    hunt, amp, f = limit_cycle(t, y, threshold=14e-6)
    assert hunt
    assert amp == pytest.approx(40e-6, rel=0.01)
    assert f == pytest.approx(300.0, rel=0.03)
    # below the threshold it oscillates but does not count as hunting
    hunt, amp, f = limit_cycle(t, y, threshold=50e-6)
    assert not hunt and amp == pytest.approx(40e-6, rel=0.01)


def test_limit_cycle_rejects_drift_and_decay():
    t = np.linspace(0.0, 10e-3, 1001)
    drift = 0.7e-3 * (1 - np.exp(-t / 3e-3))  # still settling, monotone
    decay = 20e-6 * np.exp(-t / 1e-3) * np.sin(2 * math.pi * 300 * t)  # a decaying transient
    flat = np.full_like(t, 0.7e-3)
    for y in (drift, decay, flat):
        hunt, amp, f = limit_cycle(t, y, threshold=0.0)
        assert not hunt and amp == 0.0 and math.isnan(f)


# ---- step metrics over repeats on a synthetic response ------------------------------------------


def _first_order_repeats(test, taus, null_flows, n=60001):
    """X rises to s with time constant taus[i] in repeat i and falls back with the same tau;
    the left valve leaks null_flows[i] [m^3/s] in the zero phase of repeat i."""
    t = np.linspace(0.0, test.duration, n)
    X = np.zeros_like(t)
    ql = np.zeros_like(t)
    s = test.step
    for (rise, fall, end), tau, q in zip(test.edges(), taus, null_flows):
        up = (t >= rise) & (t < fall)
        X[up] = s * (1 - np.exp(-(t[up] - rise) / tau))
        top = s * (1 - math.exp(-(fall - rise) / tau))
        down = (t >= fall) & (t <= end)
        X[down] = top * np.exp(-(t[down] - fall) / tau)
        ql[down] = q
    z = np.zeros_like(t)
    return t, {"X": X, "x_l": z, "x_r": z, "qv_l": ql, "qv_r": z, "Q_main": z, "p_l": z, "p_r": z}


def test_plain_metrics_are_the_last_repeat_first_and_worst_beside_them():
    """Three repeats with tau = 2, 1, 1.5 ms: rise_time_ms is the last repeat's (tau ln 10),
    _first the first's, _worst the slowest; the null leakage is that after the last return."""
    test = StepTest(0.5e-3, hold_time=20e-3, zero_time=10e-3, repeats=3)
    taus = (2e-3, 1e-3, 1.5e-3)
    t, h = _first_order_repeats(test, taus, (3e-6, 1e-6, 2e-6))
    m = step_metrics(t, h, test)
    ln10, ln50 = math.log(10), math.log(50)
    assert m["rise_time_ms"] == pytest.approx(taus[2] * ln10 * 1e3, abs=2e-3)
    assert m["rise_time_ms_first"] == pytest.approx(taus[0] * ln10 * 1e3, abs=2e-3)
    assert m["rise_time_ms_worst"] == pytest.approx(taus[0] * ln10 * 1e3, abs=2e-3)
    assert m["settling_time_ms"] == pytest.approx(taus[2] * ln50 * 1e3, abs=2e-3)
    assert m["fall_time_ms_worst"] == pytest.approx(taus[0] * ln10 * 1e3, abs=2e-3)
    assert m["q_null_lpm"] == pytest.approx(2e-6 * 6e4)
    assert m["q_null_lpm_first"] == pytest.approx(3e-6 * 6e4)
    assert m["q_null_lpm_worst"] == pytest.approx(3e-6 * 6e4)
    assert m["hunting"] is False and m["hunting_worst"] is False
    for k in WORST:
        assert f"{k}_worst" in m and f"{k}_first" in m and k in m


def test_never_reached_and_never_settled_are_nan_and_worst():
    """A repeat that stops at 80 % of the step: no rise time (NaN), no settling (NaN); the
    _worst of a metric with a NaN repeat is NaN (never reached is worse than any time)."""
    test = StepTest(0.5e-3, hold_time=20e-3, zero_time=10e-3, repeats=2)
    t, h = _first_order_repeats(test, (1e-3, 1e-3), (1e-6, 1e-6))
    second = t >= test.edges()[1][0]
    h["X"] = np.where(second, np.minimum(h["X"], 0.8 * test.step), h["X"])
    m = step_metrics(t, h, test)
    assert math.isnan(m["rise_time_ms"]) and math.isnan(m["settling_time_ms"])
    assert m["rise_time_ms_first"] == pytest.approx(math.log(10), abs=2e-3)
    assert math.isnan(m["rise_time_ms_worst"])


def test_settling_must_hold_to_the_end_of_the_hold():
    """A response that enters the 2 % band and leaves it again (a late excursion) has not
    settled until it re-enters for good."""
    test = StepTest(0.5e-3, hold_time=20e-3, zero_time=10e-3, repeats=1)
    t, h = _first_order_repeats(test, (1e-3,), (1e-6,))
    bump = (t > 12e-3) & (t < 13e-3)
    h["X"] = np.where(bump, 1.05 * test.step, h["X"])
    m = step_metrics(t, h, test)
    assert m["settling_time_ms"] == pytest.approx(13.0, abs=2e-3)


def test_hunting_detected_in_a_hold_and_steady_window_spans_two_periods():
    """A 150 Hz oscillation of 60 um peak to peak on the hold: hunting at 150 Hz; the
    steady-state window becomes two periods (13.3 ms) and its mean error the offset only."""
    test = StepTest(0.7e-3, hold_time=30e-3, zero_time=10e-3, repeats=1)
    t, h = _first_order_repeats(test, (1e-3,), (1e-6,))
    hold = (t > 5e-3) & (t < 30e-3)
    h["X"] = np.where(hold, 0.7e-3 - 4e-6 + 30e-6 * np.sin(2 * math.pi * 150 * t), h["X"])
    m = step_metrics(t, h, test)
    assert m["hunting"] is True
    assert m["hunting_frequency_Hz"] == pytest.approx(150.0, rel=0.05)
    assert m["hunting_amplitude_um"] == pytest.approx(60.0, rel=0.01)
    assert m["steady_state_error_um"] == pytest.approx(-4.0, abs=0.1)
    assert m["hold_ripple_um"] == pytest.approx(60.0, rel=0.01)


def test_sine_null_hold_metrics():
    """Sine metrics over the settled cycles are unchanged by a null hold after them, and the
    null leakage is the mean over the end of that hold."""
    test = SineTest(100.0, amplitude=1e-3, cycles=3, settling_cycles=1, null_time=20e-3)
    t = np.r_[np.linspace(0, test.sine_end, 4001), np.linspace(test.sine_end, test.duration, 2001)[1:]]
    w = 2 * math.pi * 100.0
    on = t <= test.sine_end
    X = np.where(on, 0.5e-3 * np.sin(w * t - math.radians(30)), 0.0)
    z = np.zeros_like(t)
    h = {"X": X, "X_ref": test(t), "qv_l": z + 1e-6, "qv_r": z + 2e-6, "x_l": z, "x_r": z}
    m = sine_metrics(t, h, test)
    assert m["phase_lag_deg"] == pytest.approx(30.0, abs=1e-3)
    assert m["amplitude_ratio_db"] == pytest.approx(20 * math.log10(0.5), abs=1e-4)
    assert m["q_null_lpm"] == pytest.approx(2e-6 * 6e4)
    assert m["q_null_total_lpm"] == pytest.approx(3e-6 * 6e4)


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


def test_threshold_bracket_and_preload(system):
    """threshold(): the step it reports reaches half of itself within 20 ms, the one below it
    does not; a smaller pre-compression (less force to overcome at null, eqs 17, 23) lowers it."""
    r = threshold(system)
    assert r["threshold_runs"] == 9
    lo, hi = r["threshold_lower_um"] * 1e-6, r["threshold_um"] * 1e-6
    assert hi / lo < 1.06

    def reaches(s):
        h = simulate(system, StepTest(s, hold_time=20e-3, zero_time=1e-4, repeats=1)).history()
        return (h["X"][h["t"] <= 20e-3] >= 0.5 * s).any()

    assert reaches(hi) and not reaches(lo)
    softer = threshold(system.with_(x0=0.9 * system.x0))
    assert softer["threshold_um"] < r["threshold_um"]
