"""A fit the model cannot make says so: the rise time of a step measured 3 ms (30 of its standard
uncertainties) slower than any amplifier natural frequency in range gives, fitting omega_n alone,
a reduced chi^2 far above 1; the fit must warn that it is a misfit and name that datum. The
same fit to data the model made (plus nothing) must not."""

import dataclasses
from pathlib import Path

import pytest
from scipy.stats import chi2

from explorer.analysis.calibration.fitting import CalibrationData, fit, measured_system, synthetic_data
from explorer.inputs.study import load_study
from explorer.physics.transient import StepTest
from explorer.physics.unknowns import unknown_by_name

ROOT = Path(__file__).resolve().parents[2]
TESTS = {"step_1mm": StepTest(step=1e-3, repeats=1), "step_0.5mm": StepTest(step=0.5e-3, repeats=1)}
WANTED = [
    ("step_1mm", "rise_time_ms", 0.1),
    ("step_1mm", "overshoot_pct", 0.5),
    ("step_0.5mm", "rise_time_ms", 0.1),
]


@pytest.fixture(scope="module")
def system():
    study = load_study(ROOT / "studies" / "paper.toml")
    return measured_system(study, {"A_r0": 1e-7, "d": 1e-3, "bender": "CMBR08", "x0": "fail-safe"})


def _fit(system, shift_ms):
    data = list(synthetic_data(system, TESTS, WANTED, {"omega_n": 1400.0}, seed=5))
    data[0] = dataclasses.replace(data[0], value=data[0].value + shift_ms)
    res = fit(
        system,
        CalibrationData(TESTS, tuple(data)),
        [unknown_by_name("omega_n")],
        starts=1,
        max_nfev=8,
        profile="none",
    )
    return res


@pytest.mark.slow
def test_misfit_is_reported_with_the_datum_that_disagrees(system):
    res = _fit(system, 3.0)
    dof = res.n_fit_points - 1
    assert res.chi2_fit > chi2.ppf(0.99, dof) and res.chi2_fit / dof > 2  # a misfit by its definition
    assert res.misfit and res.misfit["worst"][0]["quantity"] == "rise_time_ms"
    assert res.misfit["worst"][0]["test"] == "step_1mm"
    assert res.misfit["reduced_chi2"] == pytest.approx(res.chi2_fit / dof)
    assert res.warnings[0].startswith("misfit: reduced chi^2")
    assert "rise_time_ms at step_1mm" in res.warnings[0]


@pytest.mark.slow
def test_a_fit_within_the_uncertainty_is_no_misfit(system):
    res = _fit(system, 0.0)
    assert not res.misfit
    assert not any(w.startswith("misfit") for w in res.warnings)
