"""Calibration (explorer.analysis.calibration.fitting; issue 14): fits to data the model itself
made at known parameter values, with seeded noise. The truth is known, so each test can fail: a
parameter the data determine must be recovered within its reported interval, one they cannot see
must be reported as undetermined, a fit that breaks the null-leakage requirement must say so."""

from __future__ import annotations

import csv

import numpy as np
import pytest
from helpers.paths import ROOT

from explorer.analysis.calibration.fitting import (
    CalibrationData,
    fit,
    measured_system,
    pool_mapper,
    serial_mapper,
    synthetic_data,
)
from explorer.inputs.calibration_file import calibrated_study_toml, calibration_from_dict, load_calibration
from explorer.physics.transient import SineTest, StepTest, simulate
from explorer.physics.unknowns import Unknown, apply_unknowns, unknown_by_name
from explorer.plots.calibration_page import calibration_page

EXAMPLE = ROOT / "studies" / "calibration" / "paper_rig.toml"


#: the values the shipped example's metrics were made at (studies/calibration/paper_rig.toml)
EXAMPLE_TRUTH = {"filter_coefficient": 4000.0, "bw_dv": 0.20, "xi": 1.45, "omega_n": 1350.0}
PAPER = {"A_r0": 1e-7, "d": 1e-3, "bender": "CMBR08", "x0": "fail-safe"}


@pytest.fixture(scope="module")
def system(study):
    return measured_system(study, PAPER)


def _wanted(tests):
    out = []
    for name, t in tests.items():
        if t.kind == "step":
            out += [(name, "rise_time_ms", 0.1), (name, "overshoot_pct", 0.3)]
        else:
            out += [(name, "phase_lag_deg", 1.0), (name, "amplitude_ratio_db", 0.1)]
    return out


@pytest.fixture(scope="module")
def filter_fit(system):
    """N (and xi) fitted to the paper's step and sine metrics made at N = 4000 1/s, xi = 1.45."""
    tests = {
        "step_0.3mm": StepTest(step=0.3e-3, repeats=2),
        "step_1mm": StepTest(step=1e-3, repeats=1),
        "sine_50Hz": SineTest(frequency=50.0, amplitude=1e-3),
        "sine_100Hz": SineTest(frequency=100.0, amplitude=1e-3),
    }
    truth = {"filter_coefficient": 4000.0, "xi": 1.45}
    data = CalibrationData(tests, synthetic_data(system, tests, _wanted(tests), truth, seed=3))
    params = [unknown_by_name("filter_coefficient"), unknown_by_name("xi")]
    res = fit(
        system,
        data,
        params,
        holdout=["step_0.3mm"],
        starts=1,
        max_nfev=15,
        requirements={"q_null_lpm": 0.06, "hold_ripple_um": 20.0},
    )
    return res, truth


@pytest.mark.slow
def test_recovers_the_derivative_filter_within_its_interval(filter_fit):
    res, truth = filter_fit
    row = res.parameters.set_index("parameter").loc["filter_coefficient"]
    assert row["determined"] == "yes", row["statement"]
    assert row["low_95"] <= truth["filter_coefficient"] <= row["high_95"], row["statement"]
    # the interval means something: narrower than the declared range by far
    assert row["high_95"] / row["low_95"] < 0.5 * (15000.0 / 1500.0)
    assert res.chi2_fit <= res.chi2_nominal


@pytest.mark.slow
def test_every_reported_interval_holds_the_truth(filter_fit):
    res, truth = filter_fit
    for _, row in res.parameters.iterrows():
        assert row["low_95"] <= truth[row["parameter"]] <= row["high_95"], row["statement"]


@pytest.mark.slow
def test_holdout_prediction_in_summary_and_html(filter_fit):
    res, _ = filter_fit
    lines = res.summary_lines()
    assert any(line.startswith("hold-out prediction (step_0.3mm)") for line in lines)
    assert res.holdout_summary["rms_fit"] >= 0
    held = res.residuals[res.residuals["holdout"]]
    assert set(held["test"]) == {"step_0.3mm"} and len(held) == 2
    page = calibration_page(res)
    assert "Hold-out prediction" in page and "step_0.3mm" in page
    assert all(len(line) <= 160 for line in lines)


def test_beta_is_undetermined_when_only_the_largest_step_is_given(system):
    """The Bouc-Wen beta over its range (0.006-0.024 1/V) moves the 1 mm step, which the spool's
    end stop limits, by 0.12 ms of rise time and 0.02 % of overshoot (repeated step, measured
    here): below a rig's 0.2 ms / 0.5 % resolution, so the profile must stay flat. (It moves
    the 0.7 mm step's overshoot from 1.2 to 3.4 %: that test would determine it.)"""
    tests = {"step_1mm": StepTest(step=1e-3, repeats=3)}
    wanted = [("step_1mm", "rise_time_ms", 0.2), ("step_1mm", "overshoot_pct", 0.5)]
    data = CalibrationData(tests, synthetic_data(system, tests, wanted, {"bw_beta": 0.012}, seed=5))
    res = fit(system, data, [unknown_by_name("bw_beta")], starts=1, max_nfev=10, profile_points=5)
    row = res.parameters.iloc[0]
    assert row["determined"] == "no", row["statement"]
    assert "do not determine bw_beta" in row["statement"]
    assert row["interval"] == "profile"
    assert any("bw_beta is not determined" in w for w in res.warnings)
    # an undetermined estimate is not passed on: the calibrated values leave it at the study's
    assert res.undetermined == ("bw_beta",) and "bw_beta" not in res.calibrated_values
    text = calibrated_study_toml(
        "[pilot]\nbw_dv = 0.24\n", res.calibrated_values, res.unknowns, undetermined=res.undetermined
    )
    assert "bw_beta" not in text.split("\n", 1)[1] and "kept at the study's value: bw_beta" in text


def test_a_fit_that_lifts_the_valve_at_null_says_so(system):
    """Data from benders with a wide hysteresis (alpha d_v = 0.40: the remnant after a swing
    exceeds the fail-safe margin) fitted over a range that allows it: the consequences must
    warn that the valve lifts at null and breaks the null-leakage requirement."""
    wide = Unknown("bw_dv", "pilot.bw_dv", 0.12, 0.45, "")
    tests = {"step_1mm": StepTest(step=1e-3, repeats=2)}
    wanted = [("step_1mm", "rise_time_ms", 0.1), ("step_1mm", "q_null_lpm", 0.005)]
    data = CalibrationData(
        tests, synthetic_data(system, tests, wanted, {"bw_dv": 0.40}, seed=2, unknowns=(wide,))
    )
    res = fit(system, data, [wide], starts=1, max_nfev=10, profile="none", requirements={"q_null_lpm": 0.06})
    est = res.values["bw_dv"]
    assert est > 0.3
    assert any("lifts off its seat at null" in w for w in res.warnings), res.warnings
    cons = res.consequences.set_index("test").loc["step_1mm"]
    assert bool(cons["lifts_at_null_fit"]) and not bool(cons["lifts_at_null_nominal"])
    # the remnant check agrees with the model's own null leakage: lifted means it leaks more
    assert cons["q_null_lpm_fit"] > 1.5 * cons["q_null_lpm_nominal"]


def test_fit_to_a_time_history_recovers_the_filter(system, tmp_path, study):
    """A measured spool-position history (CSV as the tool writes it) through the loader."""
    truth = {"filter_coefficient": 3000.0}
    test = StepTest(step=0.5e-3, repeats=1)
    res = simulate(apply_unknowns(system, truth), test)
    frame = res.to_frame()
    rng = np.random.default_rng(0)
    sel = frame.iloc[::20]
    x = sel["X_mm"].to_numpy() + rng.normal(size=len(sel)) * 0.005
    with open(tmp_path / "step.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t_ms", "X_ref_mm", "X_mm"])
        for t, r, v in zip(sel["t_ms"], sel["X_ref_mm"], x):
            w.writerow([f"{t:.6g}", f"{r:.6g}", f"{v:.6g}"])
    spec = calibration_from_dict(
        {
            "design": {"A_r0": "0.1 mm^2", "d": "1 mm", "bender": "CMBR08"},
            "fit": {"parameters": ["filter_coefficient"], "starts": 1, "max_nfev": 10},
            "test": [
                {
                    "name": "step",
                    "step": "0.5 mm",
                    "repeats": 1,
                    "history": "step.csv",
                    "uncertainty": {"X_mm": "5 um"},
                }
            ],
        },
        study,
        where="cal.toml",
        base=tmp_path,
    )
    out = fit(system, spec.data, spec.parameters, starts=1, max_nfev=10, profile="none")
    row = out.parameters.iloc[0]
    assert row["low_95"] <= truth["filter_coefficient"] <= row["high_95"], row["statement"]
    assert out.residuals.iloc[0]["residual_fit"] < 2.0  # rms of the normalised residuals


@pytest.mark.slow
def test_serial_equals_parallel(system):
    tests = {
        "step_1mm": StepTest(step=1e-3, repeats=1),
        "sine_50Hz": SineTest(frequency=50.0, amplitude=1e-3),
    }
    data = CalibrationData(
        tests, synthetic_data(system, tests, _wanted(tests), {"filter_coefficient": 5000.0})
    )
    kw = dict(starts=1, max_nfev=6, profile="none")
    a = fit(system, data, [unknown_by_name("filter_coefficient")], mapper=serial_mapper, **kw)
    b = fit(system, data, [unknown_by_name("filter_coefficient")], mapper=pool_mapper(2), **kw)
    assert a.values == b.values
    assert a.chi2_fit == b.chi2_fit


def test_shipped_example_was_made_by_the_model(study, system):
    """studies/calibration/paper_rig_metrics.csv: each value within 4 of its standard
    uncertainties of the model at the documented truth (it is the model plus seeded noise)."""
    spec = load_calibration(EXAMPLE, study)
    sysv = apply_unknowns(system, EXAMPLE_TRUTH)
    runs = {n: simulate(sysv, t) for n, t in spec.data.tests.items()}
    assert len(spec.data.metrics) == 12
    for m in spec.data.metrics:
        v = runs[m.test].metrics[m.metric]
        assert abs(v - m.value) <= 4 * m.uncertainty, (m, v)
