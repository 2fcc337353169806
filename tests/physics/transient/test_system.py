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
