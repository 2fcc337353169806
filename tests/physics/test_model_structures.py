"""Controller structures of the full model ([controller].structure) on the paper's design,
whose plain PID hunts while holding the 0.7 mm step (48.8 um peak to peak on its worst
repeat, about 270 Hz): each structure against a hand-checked case, the dead-band
compensation's offset against its formula, and the honest consequences at null."""

from __future__ import annotations

import math

import numpy as np
import pytest

from explorer.physics.transient import model as M
from explorer.physics.transient.benches import StepTest
from explorer.physics.transient.model_params import STRUCTURES, Controller
from explorer.physics.transient.paper import paper_system
from explorer.physics.transient.system import simulate
from explorer.physics.unknowns import COMPENSATION_UNKNOWNS, apply_unknowns, nominal_values

STEP = StepTest(step=0.7e-3)


def _metrics(structure, **kw):
    res = simulate(paper_system(controller__structure=structure, **kw), STEP)
    assert res.success, res.message
    return res.metrics


def _dead_band_by_hand(system):
    """Eq (17) at the seat with the pilot pressure of turbulent orifices (11), (14), (16) in
    series: A_r0^2 (p_P - p) = A_l^2 (p - p_T), A_l = pi d r."""
    op = system.operating_point
    a0, al = system.A_r0, math.pi * system.d * system.pilot.r
    p = (a0**2 * op.supply_pressure + al**2 * op.tank_pressure) / (a0**2 + al**2)
    F_p = (p - op.tank_pressure) * math.pi * system.d**2 / 4
    b = system.bender
    return (b.k_rb * system.x0 - F_p) / b.K_dv


def test_the_plain_pid_hunts_at_hold_and_conditional_integration_stops_it():
    pid = _metrics("pid")
    assert pid["hold_ripple_um_worst"] > 40.0  # the hunting the issue measured (45 um)
    assert math.isnan(pid["settling_time_ms_worst"])
    ci = _metrics("pid+ci")
    # frozen inside +-5 um, the integrator no longer winds the valves through the dead band
    assert ci["hold_ripple_um_worst"] < 0.2 * pid["hold_ripple_um_worst"]
    assert ci["hold_ripple_um_worst"] < 20.0 and ci["settling_time_ms_worst"] < 15.0
    assert abs(ci["steady_state_error_um_worst"]) <= 10.0
    # the null is untouched: the same seat leakage after the test
    assert ci["q_null_lpm"] == pytest.approx(pid["q_null_lpm"], rel=0.02)


def test_pi_is_the_pid_without_its_derivative_term():
    a = simulate(paper_system(controller__structure="pi"), STEP)
    b = simulate(paper_system(controller__K_D=0.0), STEP)
    np.testing.assert_array_equal(a.Y[:, M.IX], b.Y[:, M.IX])
    # and without it the paper's gains overshoot (its Figure 14 compares PI and PID)
    assert a.metrics["overshoot_pct_worst"] > 3 * _metrics("pid")["overshoot_pct_worst"]


def test_the_default_structure_is_the_paper_pid_value_for_value():
    assert Controller().structure == "pid"
    a = simulate(paper_system(), STEP)
    b = simulate(paper_system(controller__structure="pid", controller__compensation_gain=0.9), STEP)
    np.testing.assert_array_equal(a.Y, b.Y)


def test_compensation_offset_is_its_formula_and_never_above_the_dead_band():
    s = paper_system(controller__structure="pid+dbc", controller__compensation_gain=0.6)
    v_db = _dead_band_by_hand(s)
    # the paper's design: about 8 V of the 100 V, the figure
    assert 7.5 < v_db < 9.5
    assert s.dead_band_voltage() == pytest.approx(v_db, rel=1e-3)
    assert s.compensation_offset() == pytest.approx(0.6 * v_db / s.amplifier.K_a, rel=1e-3)
    # the right-hand side applies it to both amplifier inputs at null (e = 0, u = 0)
    y, how = s.initial_state()
    assert how == "analytic null"
    assert y[M.IVAL] == pytest.approx(0.6 * v_db, rel=1e-3)  # the amplifier holds it
    dydt, aux = np.empty(M.NY), np.empty(M.NAUX)
    M.rhs(0.0, y, s.pack(), np.array([M.DEM_STEPS, 1, 0.0, 0.0, 0.0, 0.0]), dydt, aux)
    assert aux[M.A_VCL] == pytest.approx(s.compensation_offset(), rel=1e-9)
    assert aux[M.A_VCR] == pytest.approx(s.compensation_offset(), rel=1e-9)
    assert dydt[M.IWAL] == pytest.approx(0.0, abs=1e-6 * s.amplifier.V_max * s.amplifier.omega_n)
    assert paper_system(controller__structure="pid").compensation_offset() == 0.0
    # what still holds each seat at null: (1 - g) of the dead band's force
    assert s.null_seat_margin() == pytest.approx(0.4 * v_db * s.bender.K_dv, rel=1e-3)
    with pytest.raises(ValueError, match="compensation_gain"):
        Controller(compensation_gain=1.2)


def test_a_compensation_that_lifts_a_valve_at_null_shows_in_q_null():
    pid = _metrics("pid")
    low = _metrics("pid+dbc", controller__compensation_gain=0.25)
    high = _metrics("pid+dbc", controller__compensation_gain=0.9)
    assert pid["q_null_lpm"] < 0.05 and low["q_null_lpm"] < 0.05
    # g = 0.9 plus the hysteresis remnant after motion exceed the 3.3 N fail-safe margin
    assert high["q_null_lpm"] > 0.05
    assert high["x_null_l_um"] > 0.1 or high["x_null_r_um"] > 0.1


def test_conditional_integration_by_hand():
    s = paper_system(controller__structure="pid+ci", controller__integrator_band=5e-6)
    prm = s.pack()
    y, _ = s.initial_state()
    dydt, aux = np.empty(M.NY), np.empty(M.NAUX)
    dem = np.array([M.DEM_STEPS, 1, 0.0, 0.0, 0.0, 0.0])
    for e, w in ((2.5e-6, 1 / 17), (5e-6, 0.5), (10e-6, 16 / 17)):
        y[M.IX] = e
        M.rhs(0.0, y, prm, dem, dydt, aux)
        assert dydt[M.IIE] == pytest.approx(e * w, rel=1e-12)
    # bled inside the band
    sb = s.with_(controller__integrator_bleed=100.0)
    y[M.IX], y[M.IIE] = 0.0, 1e-7
    M.rhs(0.0, y, sb.pack(), dem, dydt, aux)
    assert dydt[M.IIE] == pytest.approx(-100.0 * 1e-7, rel=1e-12)
    # clamped while the valve the output opens sits on its open stop, the error driving it further
    y[M.IIE] = 0.0
    y[M.IX] = 20e-6  # e > 0: u > 0 opens the left valve
    y[M.IXL] = s.x_max
    M.rhs(0.0, y, prm, dem, dydt, aux)
    assert aux[M.A_UNSAT] > 0 and dydt[M.IIE] == 0.0
    y[M.IXL] = 0.0
    M.rhs(0.0, y, prm, dem, dydt, aux)
    assert dydt[M.IIE] > 0.0


def test_the_bands_meet_a_stiffer_bender_with_the_nominal_offset():
    s = paper_system(controller__structure="pid+dbc")
    nominal = s.compensation_offset()
    stiff = apply_unknowns(s, {"k_rb_factor": 1.1, "x0_offset": -3e-6}, COMPENSATION_UNKNOWNS)
    assert stiff.bender.k_rb == pytest.approx(1.1 * s.bender.k_rb)
    assert stiff.x0 == pytest.approx(s.x0 - 3e-6)
    assert stiff.compensation_offset() == pytest.approx(nominal, rel=1e-12)  # set up for the nominal part
    fresh = s.with_(bender=stiff.bender, x0=stiff.x0)  # what recomputing would have hidden
    assert fresh.compensation_offset() != pytest.approx(nominal, rel=1e-3)
    assert nominal_values(s, COMPENSATION_UNKNOWNS) == {"k_rb_factor": 1.0, "x0_offset": 0.0}


def test_every_structure_runs_and_is_a_study_choice():
    for st in STRUCTURES:
        assert _metrics(st)["rise_time_ms"] > 0
