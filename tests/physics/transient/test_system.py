"""The public entry of the full model (explorer.physics.transient.system): a system from a
study, a run's time-history frame and its reported parameters, sines and custom demands."""

import dataclasses
import types

import numpy as np
import pytest

from explorer.physics.params import MainStage, Oil, OperatingPoint
from explorer.physics.transient import (
    Amplifier,
    Controller,
    DemandTest,
    Pilot,
    SineTest,
    Solver,
    StepTest,
    simulate,
    system_from_study,
)
from explorer.physics.transient.paper import CMBR08, PAPER_DESIGN, paper_system

SECTIONS = (Pilot, Amplifier, Controller, Solver)


def test_system_from_study_namespace():
    study = types.SimpleNamespace(
        main_stage=MainStage(),
        operating_point=OperatingPoint(),
        oil=Oil(),
        pilot=Pilot(C_rb=30.0),
        amplifier=Amplifier(),
        controller=Controller(),
        solver=Solver(),
    )
    s = system_from_study(study, bender=CMBR08, **PAPER_DESIGN)
    assert s.pilot.C_rb == 30.0 and s.x_max == PAPER_DESIGN["x_max"]
    bare = types.SimpleNamespace(main_stage=MainStage(), operating_point=OperatingPoint(), oil=Oil())
    assert system_from_study(bare, bender=CMBR08, **PAPER_DESIGN).pilot == Pilot()
    with pytest.raises(ValueError, match="A_r0"):
        system_from_study(bare, bender=CMBR08, **{**PAPER_DESIGN, "A_r0": -1.0})


def test_result_frame_columns_and_units(result):
    df = result.to_frame()
    for col in (
        "t_ms",
        "X_ref_mm",
        "X_mm",
        "v_mps",
        "x_l_mm",
        "x_r_mm",
        "p_l_bar",
        "p_r_bar",
        "qv_l_lpm",
        "qv_r_lpm",
        "V_amp_l_V",
        "V_amp_r_V",
    ):
        assert col in df.columns
    h = result.history()
    np.testing.assert_allclose(df["X_mm"], h["X"] * 1e3)
    np.testing.assert_allclose(df["p_l_bar"], h["p_l"] * 1e-5)
    np.testing.assert_allclose(df["qv_r_lpm"], h["qv_r"] * 6e4)
    assert df["t_ms"].iloc[-1] == pytest.approx(20.0)
    assert df["X_ref_mm"].max() == pytest.approx(0.5)


def test_result_reports_every_parameter(result):
    p, u = result.parameters, result.units
    for cls, sec in zip(SECTIONS, ("pilot", "amplifier", "controller", "solver")):
        for f in dataclasses.fields(cls):
            assert f"{sec}.{f.name}" in p and f"{sec}.{f.name}" in u
    for key in (
        "oil.bulk_modulus",
        "oil.polytropic_index",
        "oil.air_fraction",
        "design.x_max",
        "bender.k_rb",
        "derived.p_null",
        "derived.p_cr_fixed_orifice",
    ):
        assert key in p
    assert result.parameters["initial_condition"] == "analytic null"


def test_sine_run_and_custom_demand():
    s = paper_system()
    r = simulate(s, SineTest(50.0, cycles=1, settling_cycles=1, null_time=0.0))
    assert r.success and {"phase_lag_deg", "amplitude_ratio_db"} <= set(r.metrics)
    assert 0 < r.metrics["phase_lag_deg"] < 90

    def ramp(t):
        return min(t / 10e-3, 1.0) * 0.4e-3

    ramp.duration = 15e-3
    q = simulate(s, ramp)
    assert q.success
    h = q.history()
    assert h["X_ref"][-1] == pytest.approx(0.4e-3)
    assert h["X"][-1] == pytest.approx(0.4e-3, abs=0.05e-3)
    assert simulate(s, DemandTest(ramp, 15e-3)).metrics["x_open_max_mm"] == pytest.approx(
        q.metrics["x_open_max_mm"]
    )
    with pytest.raises(TypeError):
        simulate(s, 3.0)


@pytest.mark.parametrize(
    "pilot",
    [
        {},
        {"area_join": "max"},
        {"valve_hydraulic_diameter": "annulus"},
        {"transition_pressure": 2e5},
        {"bore_limit": False},
    ],
    ids=["default", "max join", "annulus", "fixed p_cr", "no bore limit"],
)
def test_the_metrics_outputs_are_the_full_auxiliary_historys_bit_for_bit(pilot):
    """A run computes only the auxiliary outputs its metrics read (METRIC_AUX, through the
    functions the right-hand side calls), and the whole auxiliary history on first use: the
    metrics' columns equal the right-hand side's own, bit for bit, under every pilot option
    that changes the piezo-valve or main-stage flow, on a step and on a sine demand."""
    from explorer.physics.transient.system import _AUX_INDEX, METRIC_AUX, _aux_history, _metric_aux

    system = dataclasses.replace(paper_system(), pilot=dataclasses.replace(Pilot(), **pilot))
    for test in (StepTest(0.7e-3, hold_time=5e-3, zero_time=5e-3, repeats=1), SineTest(100.0, cycles=2)):
        r = simulate(system, test)
        assert r.success, r.message
        assert r._aux is None  # the metrics did not need the whole history
        prm, dem = system.pack(), test.pack()
        full = _aux_history(r.t, r.Y, prm, dem)
        part = _metric_aux(r.t, r.Y, prm, dem)
        for j, name in enumerate(METRIC_AUX):
            assert np.array_equal(part[:, j], full[:, _AUX_INDEX[name]]), name
        assert np.array_equal(r.aux, full) and r._aux is not None
        h = r.history()
        assert np.array_equal(h["qv_l"], full[:, _AUX_INDEX["qv_l"]]) and np.ptp(h["qv_l"]) > 0.0


def test_a_failed_runs_auxiliary_history_is_nan():
    r = simulate(paper_system(), StepTest(0.5e-3), solver=Solver(max_steps=20))
    assert not r.success
    from explorer.physics.transient.model import AUX

    assert r.aux.shape == (r.t.size, len(AUX)) and np.isnan(r.aux).all()
    h = r.history()
    assert all(np.isnan(h[name]).all() for name, *_ in AUX)
