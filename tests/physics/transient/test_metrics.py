"""Metrics of a transient run (explorer.physics.transient.metrics): definitions on signals whose
answer is known in closed form (first-order responses, known sines, limit cycles, repeats), and
the keys a step run reports."""

import math

import numpy as np
import pytest

from explorer.physics.params import MainStage, Oil, OperatingPoint
from explorer.physics.transient import SineTest, StepTest
from explorer.physics.transient.metrics import WORST, limit_cycle, sine_metrics, step_metrics


def test_step_metric_keys(result):
    for k in (
        "rise_time_ms",
        "overshoot_pct",
        "settling_time_ms",
        "steady_state_error_um",
        "x_open_max_mm",
        "x_open_max_l_mm",
        "x_open_max_r_mm",
        "v_max_mps",
        "qv_max_lpm",
        "q_null_lpm",
        "q_null_l_lpm",
        "q_null_r_lpm",
        "Q_setpoint_lpm",
        "hold_ripple_um",
    ):
        assert k in result.metrics
    # eq (5) at the mean held position X = 0.5 mm + steady-state error, with the default area
    # join b (|X| + c): C_D b (X + c) sqrt((p_P - p_T)/rho0); linear in X > 0, so the mean flow
    # is the flow at the mean position (0.2 %: the position ripples within the window)
    ms, op, oil = MainStage(), OperatingPoint(), Oil()
    X = 0.5e-3 + result.metrics["steady_state_error_um"] * 1e-6 + ms.radial_clearance
    Q = (
        oil.discharge_coefficient
        * ms.slot_width
        * X
        * math.sqrt((op.supply_pressure - op.tank_pressure) / oil.density)
    )
    assert result.metrics["Q_setpoint_lpm"] == pytest.approx(Q * 6e4, rel=0.002)


def test_step_metrics_on_a_first_order_response():
    """X = s (1 - exp(-t/tau)): rise to 90 % at tau ln 10, 2 % settling at tau ln 50, no
    overshoot; resolved to the 1 us sampling."""
    tau, s = 1e-3, 0.5e-3
    test = StepTest(s, hold_time=20e-3, zero_time=10e-3, repeats=1)
    t = np.linspace(0, test.duration, 30001)
    X = np.where(t < 20e-3, s * (1 - np.exp(-t / tau)), s * (1 - math.exp(-20)) * np.exp(-(t - 20e-3) / tau))
    z = np.zeros_like(t)
    h = {"X": X, "x_l": z, "x_r": z, "qv_l": z + 1e-6, "qv_r": z, "Q_main": z, "p_l": z, "p_r": z}
    m = step_metrics(t, h, test)
    assert m["rise_time_ms"] == pytest.approx(tau * math.log(10) * 1e3, abs=1e-3)
    assert m["settling_time_ms"] == pytest.approx(tau * math.log(50) * 1e3, abs=1e-3)
    assert m["overshoot_pct"] == 0.0
    assert m["fall_time_ms"] == pytest.approx(tau * math.log(10) * 1e3, abs=1e-3)
    assert m["q_null_lpm"] == pytest.approx(0.06)


def test_sine_metrics_on_a_known_response():
    """X = 0.5 A sin(w t - 30 deg) against A sin(w t): -6.02 dB and 30 deg of lag."""
    test = SineTest(100.0, amplitude=1e-3, cycles=3, settling_cycles=1, null_time=0.0)
    t = np.linspace(0, test.duration, 4001)
    w = 2 * math.pi * 100.0
    h = {"X": 0.5e-3 * np.sin(w * t - math.radians(30)) + 2e-6, "X_ref": 1e-3 * np.sin(w * t)}
    m = sine_metrics(t, h, test)
    assert m["amplitude_ratio_db"] == pytest.approx(20 * math.log10(0.5), abs=1e-4)
    assert m["phase_lag_deg"] == pytest.approx(30.0, abs=1e-3)
    assert m["X_mean_um"] == pytest.approx(2.0, abs=1e-3)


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


def test_windows_by_bisection_are_the_masks_samples():
    """The metrics take their windows of the sorted output grid by bisection: the same samples as
    the mask t0 <= t <= t1 (or t < t1), so the same means to the last bit, on grids like the
    runs' (uniform, and a sine's: whole periods then the hold) and on windows that fall on a
    sample, between samples, outside the grid or are empty."""
    from explorer.physics.transient.metrics import _mean, _ptp, _window

    rng = np.random.default_rng(7)
    grids = [
        np.linspace(0.0, 0.12, 12001),
        np.r_[np.linspace(0.0, 0.05, 5001), np.linspace(0.05, 0.07, 2001)[1:]],
        np.sort(rng.uniform(0.0, 1.0, 500)),
    ]
    for t in grids:
        y = rng.normal(size=(t.size, 20))[:, 3]  # a column of the history: a strided view, as in a run
        edges = np.r_[t[rng.integers(0, t.size, 40)], rng.uniform(-0.1, 1.1 * t[-1], 40)]
        for t0, t1 in zip(edges[:40], edges[40:]):
            for a, b in ((t0, t1), (t1, t0), (t0, t0), (t0, math.nan), (math.nan, t1)):
                mask = (t >= a) & (t <= b)
                w = _window(t, a, b)
                assert np.array_equal(np.flatnonzero(mask), np.arange(t.size)[w])
                open_mask = (t >= a) & (t < b)
                assert np.array_equal(
                    np.flatnonzero(open_mask), np.arange(t.size)[_window(t, a, b, closed=False)]
                )
                if mask.any():
                    assert _mean(y[w]) == float(np.mean(y[mask]))
                    assert _ptp(y[w]) == float(np.ptp(y[mask]))
                else:
                    assert math.isnan(_mean(y[w])) and math.isnan(_ptp(y[w]))
