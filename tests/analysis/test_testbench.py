"""The virtual test bench (explorer.analysis.bench.testbench; issue 13): frequency response
against a direct sine simulation and its trends, the datasheet's summary, the leakage curve, the
null leakage after motion, the API's pandas tables. Coarse grids keep it fast."""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers.paths import ROOT

from explorer.analysis.bench.testbench import (
    DatasheetSpec,
    build_datasheet,
    frequency_response_jobs,
    serial_runner,
)
from explorer.physics.transient import SineTest, simulate
from explorer.physics.transient.flowcurve import hold_test
from explorer.physics.transient.leakage import quiescent_flow
from explorer.physics.transient.paper import paper_system


@pytest.fixture(scope="module")
def system():
    return paper_system()


def test_frequency_point_at_1mm_50Hz_equals_a_direct_sine_simulation(system):
    """The datasheet's point (2 settling + 2 analysed cycles) against `explorer simulate --sine 50`
    (SineTest defaults: 2 + 3 cycles): phase within 1 deg, amplitude ratio within 0.1 dB."""
    spec = DatasheetSpec()
    jobs = frequency_response_jobs(system, spec, [100.0], frequencies=[50.0])
    assert jobs[0].test.amplitude == pytest.approx(1e-3) and jobs[0].test.offset == 0.0
    rec = serial_runner(jobs)[jobs[0].label]
    direct = simulate(system, SineTest(frequency=50.0, amplitude=1e-3)).metrics
    assert abs(rec["metrics"]["phase_lag_deg"] - direct["phase_lag_deg"]) < 1.0
    assert abs(rec["metrics"]["amplitude_ratio_db"] - direct["amplitude_ratio_db"]) < 0.1


@pytest.fixture(scope="module")
def coarse(system):
    spec = DatasheetSpec(
        amplitudes_pct=(5.0, 90.0),
        frequencies_Hz=(5.0, 30.0, 100.0, 200.0, 400.0),
        refine=1,
        steps_pct=(100.0,),
        step_repeats=1,
        sweep_time_s=0.2,
        leakage_positions_pct=(-50.0, -10.0, 0.0, 10.0, 50.0),
        supply_factors=(1.0,),
    )
    return build_datasheet(system, spec, name="paper")


def test_amplitude_ratio_tends_to_0dB_and_lag_grows_with_frequency(coarse):
    fr = coarse.frequency_response
    for amp in (5.0, 90.0):
        part = fr[fr["amplitude_pct"] == amp].sort_values("frequency_Hz")
        assert part["frequency_Hz"].iloc[0] == 5.0
        assert abs(part["amplitude_ratio_db"].iloc[0]) < 0.6, part
        assert part["phase_lag_deg"].iloc[0] < 6.0
        lag = part["phase_lag_deg"].to_numpy()
        assert np.all(np.diff(lag) > 0), part


def test_small_amplitude_is_not_slower_than_large(coarse):
    """The velocity limit: -3 dB and -90 deg frequencies of 5 % not below those of 90 %."""
    a = coarse.amplitudes.set_index("amplitude_pct")
    for col in ("f_minus3dB_Hz", "f_minus90deg_Hz"):
        assert math.isfinite(a.loc[90.0, col]) and math.isfinite(a.loc[5.0, col])
        assert a.loc[5.0, col] >= a.loc[90.0, col]
    assert coarse.summary["amplitudes"][0]["amplitude_mm"] == pytest.approx(0.05)


def test_summary_has_the_contract_keys(coarse):
    s = coarse.summary
    for key in (
        "amplitudes",
        "hysteresis_pct",
        "threshold_pct",
        "q_null_lpm",
        "quiescent_flow_max_lpm",
        "flow_gain_null_lpm_per_mm",
        "linearity_error_pct",
        "symmetry_error_pct",
        "rise_time_ms",
        "transfer_function",
    ):
        assert key in s
    assert set(s["amplitudes"][0]) >= {"amplitude_pct", "amplitude_mm", "f_minus3dB_Hz", "f_minus90deg_Hz"}
    assert {"omega_n_rad_s", "zeta"} <= set(s["transfer_function"])
    assert list(coarse.frequency_response.columns[:4]) == [
        "amplitude_pct",
        "frequency_Hz",
        "amplitude_ratio_db",
        "phase_lag_deg",
    ]
    assert coarse.failures == []


def test_leakage_curve_peaks_at_null(coarse, system):
    lk = coarse.leakage.set_index("position_pct")
    assert lk["total_lpm"].idxmax() == 0.0
    # the main-stage part at null is eq (5) with A_r,s = b c (eq 4) on both paths, computed here
    op, oil, ms = system.operating_point, system.oil, system.main_stage
    q = (
        2
        * 0.7
        * ms.slot_width
        * ms.radial_clearance
        * math.sqrt((op.supply_pressure - op.tank_pressure) / oil.density)
    )
    assert lk.loc[0.0, "main_stage_lpm"] == pytest.approx(q * 6e4, rel=1e-9)
    # the pilot part at null: the fixed orifice in series with the roughness leakage, both valves
    assert lk.loc[0.0, "pilot_lpm"] == pytest.approx(2 * system.null_leakage_analytic() * 6e4, rel=0.05)


def test_api_returns_pandas_tables():
    import pandas as pd

    import explorer
    from explorer.inputs.study import load_study

    study = load_study(ROOT / "studies" / "paper.toml")
    design = {"A_r0": "0.1 mm^2", "d": "1 mm", "bender": "CMBR08"}
    fr = explorer.frequency_response(study, design, amplitudes=[90], frequencies=[5, 100], refine=0)
    assert isinstance(fr, pd.DataFrame) and list(fr["frequency_Hz"]) == [5.0, 100.0]
    assert isinstance(fr.attrs["amplitudes"], pd.DataFrame)
    spec = DatasheetSpec(
        amplitudes_pct=(90.0,),
        frequencies_Hz=(5.0, 100.0),
        refine=0,
        steps_pct=(100.0,),
        step_repeats=1,
        sweep_time_s=0.2,
        leakage_positions_pct=(0.0,),
        supply_factors=(1.0,),
    )
    ds = explorer.datasheet(study, design, spec=spec)
    assert isinstance(ds.headline, pd.DataFrame) and isinstance(ds.leakage, pd.DataFrame)
    assert ds.summary["reference"]["rise_time_ms"] == 7.0


def test_null_leakage_is_measured_after_motion_at_every_supply(system):
    """The datasheet's null leakage (headline and supply rows) was a hold from rest, before any
    motion: at 1.3 x supply 0.30 L/min against 0.49 after one 1 mm step. Now it is the largest
    step's last return to zero, as the confirmation measures it; the at-rest figure is kept,
    labelled. No hold from rest is simulated at the other supplies any more."""
    from explorer.analysis.bench.testbench import datasheet_jobs
    from explorer.physics.transient.benches import StepTest

    spec = DatasheetSpec(
        amplitudes_pct=(90.0,),
        frequencies_Hz=(100.0,),
        refine=0,
        steps_pct=(100.0,),
        step_repeats=1,
        sweep_time_s=0.2,
        leakage_positions_pct=(0.0,),
        supply_factors=(1.0, 1.3),
        sensitivity_amplitude_pct=90.0,
    )
    jobs = datasheet_jobs(system, spec)
    assert [j.label for j in jobs if j.kind == "hold"] == ["hold|0|1"]
    ds = build_datasheet(system, spec, name="paper")
    assert ds.failures == []
    sens = ds.sensitivity.set_index("supply_factor")
    high = system.with_(operating_point__supply_pressure=system.operating_point.supply_pressure * 1.3)
    after = simulate(high, StepTest(step=1e-3, repeats=1)).metrics["q_null_total_lpm"]  # both valves
    rest = simulate(high, hold_test(0.0))
    h = rest.history()
    at_rest = (
        quiescent_flow(h["t"], {k: np.asarray(h[k]) for k in ("X", "qv_l", "qv_r")}, high, 40e-3)["pilot"]
        * 6e4
    )
    assert after > 1.2 * at_rest  # the two states differ on this design
    assert sens.loc[1.3, "q_null_pilot_lpm"] == pytest.approx(after, rel=0.05)
    one = simulate(system, StepTest(step=1e-3, repeats=1)).metrics["q_null_total_lpm"]
    assert ds.summary["q_null_pilot_lpm"] == pytest.approx(one, rel=0.05)
    assert sens.loc[1.0, "q_null_pilot_lpm"] == ds.summary["q_null_pilot_lpm"]
    assert "after the last return to zero" in ds.summary["q_null_measured"]
    # the hold from rest is still reported, and named so
    assert ds.summary["q_null_pilot_at_rest_lpm"] == pytest.approx(
        ds.leakage.set_index("position_pct").loc[0.0, "pilot_lpm"]
    )
    figures = dict(zip(ds.headline["figure"], ds.headline["value"]))
    assert any("after the steps" in f for f in figures) and any(
        "at rest before any motion" in f for f in figures
    )
