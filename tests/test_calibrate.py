"""Calibration (issue 14): fits to data the model itself made at known parameter values, with
seeded noise. The truth is known, so each test can fail: a parameter the data determine must
be recovered within its reported interval, one they cannot see must be reported as
undetermined, a fit that breaks the null-leakage requirement must say so."""

from __future__ import annotations

import csv
import math
import os
import tomllib
from pathlib import Path

import numpy as np
import pytest

from explorer.analysis.calibration.fitting import (
    CalibrationData,
    design_system,
    fit,
    pool_mapper,
    serial_mapper,
    synthetic_data,
)
from explorer.cli.commands import main
from explorer.core.errors import StudyError
from explorer.core.io import read_text_file
from explorer.inputs.calibration_file import calibrated_study_toml, calibration_from_dict, load_calibration
from explorer.inputs.study import load_study
from explorer.physics.transient import SineTest, StepTest, simulate
from explorer.physics.unknowns import Unknown, apply_unknowns, unknown_by_name
from explorer.plots.calibration_figures import calibration_page

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = ROOT / "studies" / "calibration" / "paper_rig.toml"
#: the values the shipped example's metrics were made at (studies/calibration/paper_rig.toml)
EXAMPLE_TRUTH = {"filter_coefficient": 4000.0, "bw_dv": 0.20, "xi": 1.45, "omega_n": 1350.0}
PAPER = {"A_r0": 1e-7, "d": 1e-3, "bender": "CMBR08", "x0": "fail-safe"}


@pytest.fixture(scope="module")
def study():
    return load_study(ROOT / "studies" / "paper.toml")


@pytest.fixture(scope="module")
def system(study):
    return design_system(study, PAPER)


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


def test_recovers_the_derivative_filter_within_its_interval(filter_fit):
    res, truth = filter_fit
    row = res.parameters.set_index("parameter").loc["filter_coefficient"]
    assert row["determined"] == "yes", row["statement"]
    assert row["low_95"] <= truth["filter_coefficient"] <= row["high_95"], row["statement"]
    # the interval means something: narrower than the declared range by far
    assert row["high_95"] / row["low_95"] < 0.5 * (15000.0 / 1500.0)
    assert res.chi2_fit <= res.chi2_nominal


def test_every_reported_interval_holds_the_truth(filter_fit):
    res, truth = filter_fit
    for _, row in res.parameters.iterrows():
        assert row["low_95"] <= truth[row["parameter"]] <= row["high_95"], row["statement"]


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


def test_cli_writes_a_calibrated_study_every_command_reads(tmp_path, capsys, study):
    data = tomllib.loads(EXAMPLE.read_text())
    cal = tmp_path / "cal.toml"
    metrics = (ROOT / "studies" / "calibration" / "paper_rig_metrics.csv").resolve()
    cal.write_text(
        EXAMPLE.read_text()
        .replace('file = "paper_rig_metrics.csv"', f'file = "{metrics}"')
        .replace(
            'parameters = ["filter_coefficient", "bw_dv", "xi", "omega_n"]',
            'parameters = ["filter_coefficient"]\nprofile = "none"\nmax_nfev = 8',
        )
        .replace("starts = 2", "starts = 1")
    )
    assert data["fit"]["holdout"] == ["step_0.7mm"]
    out = tmp_path / "out"
    rc = main(
        [
            "calibrate",
            str(ROOT / "studies" / "paper.toml"),
            "--data",
            str(cal),
            "--out",
            str(out),
            "--jobs",
            "1",
        ]
    )
    text = capsys.readouterr().out
    assert rc == 0
    assert "hold-out prediction (step_0.7mm)" in text
    for f in (
        "calibration.html",
        "parameters.csv",
        "residuals.csv",
        "consequences.csv",
        "calibration.json",
        "calibrated_study.toml",
    ):
        assert (out / f).is_file(), f
    new = load_study(out / "calibrated_study.toml")
    assert new.name == "paper_calibrated"
    fitted = float(next(csv.DictReader(open(out / "parameters.csv")))["estimate"])
    assert math.isclose(new.controller.filter_coefficient, fitted, rel_tol=1e-5)
    assert new.controller.filter_coefficient != study.controller.filter_coefficient
    assert "# calibrated" in (out / "calibrated_study.toml").read_text()  # comments and layout kept
    assert "# The paper's study" in (out / "calibrated_study.toml").read_text()


# ---- the loader: file, row, column, value, what is allowed --------------------------------


def _base(**over):
    d = {
        "design": {"A_r0": "0.1 mm^2", "d": "1 mm", "bender": "CMBR08"},
        "fit": {"parameters": ["filter_coefficient"]},
        "test": [{"name": "s1", "step": "1 mm"}],
        "metric": [{"test": "s1", "metric": "rise_time_ms", "value": 5.5, "uncertainty": 0.2}],
    }
    d.update(over)
    return d


@pytest.mark.parametrize(
    "change, message",
    [
        ({"fit": {"parameters": ["filter_coeficient"]}}, "did you mean 'filter_coefficient'"),
        (
            {"fit": {"parameters": ["xi"], "starts": 0}},
            "[fit].starts: 0; must be a whole number from 1 to 64",
        ),
        ({"fit": {"parameters": ["xi"], "holdout": ["s1"]}}, "leaves no measured test to fit"),
        (
            {"fit": {"parameters": ["xi"], "bounds": {"xi": {"min": 1.6, "max": 1.5}}}},
            "min 1.6 must be below max 1.5",
        ),
        ({"design": {"A_r0": "0.1 mm^2", "d": "1 mm", "bender": "CMBR09"}}, "unknown bender 'CMBR09'"),
        ({"test": [{"name": "s1", "step": "2 mm"}]}, "within the spool stroke 1 mm"),
        ({"test": [{"name": "s1", "sine": "50 Hz", "step": "1 mm"}]}, "exactly one of 'step'"),
        (
            {"metric": [{"test": "s1", "metric": "rise_time", "value": 5.5, "uncertainty": 0.2}]},
            "metric 'rise_time' is not one a step test reports",
        ),
        (
            {"metric": [{"test": "s2", "metric": "rise_time_ms", "value": 5.5, "uncertainty": 0.2}]},
            "test 's2'",
        ),
        (
            {"metric": [{"test": "s1", "metric": "rise_time_ms", "value": 5.5, "uncertainty": 0}]},
            "must be > 0",
        ),
        (
            {"metric": [{"test": "s1", "metric": "rise_time_ms", "value": float("nan"), "uncertainty": 1}]},
            "must be a finite number",
        ),
    ],
)
def test_bad_calibration_tables_name_what_is_wrong(study, change, message):
    with pytest.raises(StudyError) as exc:
        calibration_from_dict(_base(**change), study, where="cal.toml")
    assert message in str(exc.value)
    assert str(exc.value).startswith("cal.toml")


def test_bad_history_and_metrics_files_name_file_row_and_column(study, tmp_path):
    (tmp_path / "h.csv").write_text("t_ms,X_mm\n0,0\n1,abc\n")
    t = {"name": "s1", "step": "1 mm", "history": "h.csv", "uncertainty": {"X_mm": "5 um"}}
    with pytest.raises(StudyError, match=r"h\.csv, row 3, column 'X_mm': 'abc' is not a number"):
        calibration_from_dict(_base(test=[t]), study, where="cal.toml", base=tmp_path)
    (tmp_path / "h.csv").write_text("t_ms,X_mm,X_rf_mm\n0,0,0\n1,0.1,0\n")
    with pytest.raises(StudyError, match=r"unknown column 'X_rf_mm'.*X_ref_mm"):
        calibration_from_dict(_base(test=[t]), study, where="cal.toml", base=tmp_path)
    # a set point that is not the test's: the file belongs to another test
    (tmp_path / "h.csv").write_text("t_ms,X_ref_mm,X_mm\n" + "".join(f"{i},0.5,0.5\n" for i in range(1, 10)))
    with pytest.raises(StudyError, match=r"set point 0.5 mm .* demands 1 mm"):
        calibration_from_dict(_base(test=[t]), study, where="cal.toml", base=tmp_path)
    (tmp_path / "m.csv").write_text("test,metric,value,uncertainty\ns1,rise_time_ms,5.5,x\n")
    with pytest.raises(StudyError, match=r"m\.csv, row 2, column 'uncertainty'"):
        calibration_from_dict(
            _base(metric=[], metrics={"file": "m.csv"}), study, where="cal.toml", base=tmp_path
        )


def test_input_files_must_be_regular_files(tmp_path):
    with pytest.raises(StudyError, match="is a directory"):
        read_text_file(tmp_path, what="metrics file", limit=100)
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    with pytest.raises(StudyError, match="is a FIFO"):
        read_text_file(fifo, what="metrics file", limit=100)
    with pytest.raises(StudyError, match="under /proc"):
        read_text_file("/proc/self/environ", what="metrics file", limit=100)
    big = tmp_path / "big.csv"
    big.write_text("x" * 200)
    with pytest.raises(StudyError, match="at most 100 bytes"):
        read_text_file(big, what="metrics file", limit=100)
    bom = tmp_path / "bom.csv"
    bom.write_bytes(b"\xef\xbb\xbftest\n")
    assert read_text_file(bom, what="metrics file", limit=100) == "test\n"


def test_cli_user_error_is_one_line(tmp_path, capsys):
    bad = tmp_path / "cal.toml"
    bad.write_text('[design]\nA_r0 = "0.1 mm^2"\nd = "1 mm"\nbender = "CMBR08"\n[fit]\nparameters = ["N"]\n')
    rc = main(
        ["calibrate", str(ROOT / "studies" / "paper.toml"), "--data", str(bad), "--out", str(tmp_path / "o")]
    )
    err = capsys.readouterr().err
    assert rc == 2
    assert err.count("\n") == 1 and "unknown parameter 'N'" in err
    assert not (tmp_path / "o").exists()
