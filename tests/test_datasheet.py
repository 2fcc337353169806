"""Issue 13: the virtual test bench. Frequency response against a direct sine simulation and
its trends, the flow-curve figures against eq (5) and a synthetic loop, the leakage curve, the
second-order fit against a known transfer function. Coarse grids keep it fast."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from explorer.analysis.bench.testbench import (
    DatasheetSpec,
    build_datasheet,
    frequency_response_jobs,
    serial_runner,
)
from explorer.physics.transient import SineTest, simulate
from explorer.physics.transient.flowcurve import flow_curve, hold_test, load_flow, triangle_test
from explorer.physics.transient.freqresp import crossing, refinement_frequencies, unwrap_lag
from explorer.physics.transient.leakage import main_stage_leakage, quiescent_flow
from explorer.physics.transient.linearfit import fit_second_order, second_order_response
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


def test_main_stage_leakage_falls_off_null_as_one_over_overlap(system):
    q = main_stage_leakage(np.array([0.0, 1e-4, 2e-4]), system)
    assert q[0] > q[1] > q[2]
    assert q[1] / q[2] == pytest.approx(2.0)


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


def test_quiescent_flow_of_a_hold_is_the_mean_of_the_window(system):
    test = hold_test(5e-4)
    r = simulate(system, test)
    q = quiescent_flow(r.t, r.history(), system, test.duration)
    assert q["X"] == pytest.approx(5e-4, rel=0.05)
    assert q["total"] == pytest.approx(q["pilot"] + q["main"])


def test_second_order_fit_recovers_a_known_transfer_function():
    f = np.geomspace(5, 400, 25)
    g = second_order_response(f, 1200.0, 0.45, 2e-4)  # scipy.signal.freqs, independent of the fit
    sol = fit_second_order(f, 20 * np.log10(np.abs(g)), -np.degrees(np.unwrap(np.angle(g))))
    assert sol.omega_n == pytest.approx(1200.0, rel=1e-4)
    assert sol.zeta == pytest.approx(0.45, rel=1e-4)
    assert sol.dead_time == pytest.approx(2e-4, rel=1e-3)


def test_crossing_and_refinement_on_a_first_order_lag():
    """First order 1/(1 + s/w_c): -3.01 dB and 45 deg at f_c; -90 deg never. The refinement
    round brings the interpolated crossing closer."""
    fc = 80.0

    def response(f):
        return -10 * np.log10(1 + (f / fc) ** 2), np.degrees(np.arctan(f / fc))

    level = -10 * math.log10(2)
    f = np.geomspace(5, 500, 12)
    ratio, lag = response(f)
    coarse = crossing(f, ratio, level, falling=True)
    assert coarse == pytest.approx(fc, rel=0.03)
    assert crossing(f, lag, 45.0, falling=False) == pytest.approx(fc, rel=0.03)
    assert math.isnan(crossing(f, lag, 90.0, falling=False))
    extra = np.array(refinement_frequencies(f, ratio, lag, n=3))
    assert len(extra) == 3 and all(f[0] < x < f[-1] for x in extra)
    f2 = np.r_[f, extra]
    r2, _ = response(f2)
    fine = crossing(f2, r2, level, falling=True)
    assert abs(fine - fc) < 0.5 * abs(coarse - fc)
    assert np.allclose(unwrap_lag([1, 2, 3], [170.0, -175.0, -160.0]), [170.0, 185.0, 200.0])


def test_load_flow_is_signed_and_zero_at_null(system):
    q = load_flow(np.array([-1e-3, 0.0, 1e-3]), system)
    assert q[1] == 0.0 and q[0] == pytest.approx(-q[2])


def test_api_returns_pandas_tables():
    import pandas as pd

    import explorer
    from explorer.inputs.study import load_study

    study = load_study(Path(__file__).resolve().parents[1] / "studies" / "paper.toml")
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
