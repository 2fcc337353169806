"""Physics checks of the full model, derived from its equations (docs/model.md Section 3), on the
paper's design (A_r0 = 0.1 mm^2, d = 1 mm, CMBR08, x0 = 0.05793 mm, x_max = 0.05406 mm).

Nothing here compares with the paper's transient figures; the checks follow from the
equations: steady null, force balance at a held set point, valve states, mass balance,
mirror symmetry, and the paper's statement that the 1 mm step reaches the simplified
model's x_max and v_max (docs/model.md, Section 4 / Table 3).
"""

import math

import numpy as np
import pytest

from explorer.physics.transient import DemandTest, Solver, StepTest, simulate

X_MAX_SIMPLIFIED = 0.05406e-3  # m, Table 3 of the paper (eq 29)
V_MAX_DESIGN = 0.25  # m/s, Table 2: the design velocity of eqs (27)-(30)


@pytest.fixture(scope="module")
def step05(system):
    r = simulate(system, StepTest(0.5e-3, repeats=1))
    assert r.success, r.message
    return r


@pytest.fixture(scope="module")
def step1(system):
    r = simulate(system, StepTest(1e-3, repeats=1))
    assert r.success, r.message
    return r


def _window(h, t0, t1):
    return (h["t"] >= t0) & (h["t"] <= t1)


def test_initial_state_is_a_steady_null(system):
    """With zero demand nothing moves: the initial state solves the equations at rest."""
    r = simulate(system, DemandTest(lambda t: 0.0, 5e-3))
    assert r.success, r.message
    h = r.history()
    # spool: exactly symmetric, so X stays at 0 to round-off
    assert np.abs(h["X"]).max() < 1e-12
    # pressures constant to 1e-6 of p_P: a balance error of 1e-6 p_P would drift visibly in 5 ms
    assert np.ptp(h["p_l"]) < 1e-6 * system.operating_point.supply_pressure
    # seated: the gap is the (negative) contact penetration, constant
    assert (h["x_l"] < 0).all() and np.ptp(h["x_l"]) < 1e-12


def test_null_leakage_equals_series_orifice_balance(system):
    """Null leakage per valve = C_D A_r0 A_lv sqrt(2 (p_P - p_T)/rho0)/sqrt(A_r0^2 + A_lv^2),
    eqs (11), (14), (16) in series. The model's orifices have a laminar region; at null the
    pressure drops (0.2 bar and 209 bar) are 50x and 15000x their transition pressures, so
    the turbulent formula must hold to 1e-3."""
    q = system.null_leakage_analytic()
    assert q * 6e4 == pytest.approx(
        0.02923, abs=5e-5
    )  # 0.029 L/min per valve, docs/model.md "a few hundredths"
    r = simulate(system, DemandTest(lambda t: 0.0, 2e-3))
    h = r.history()
    assert h["qv_l"][-1] == pytest.approx(q, rel=1e-3)
    assert h["qv_r"][-1] == pytest.approx(q, rel=1e-3)
    assert h["q0_l"][-1] == pytest.approx(q, rel=1e-3)


def test_null_leakage_after_the_return(step05, system):
    """After 0.5 mm and back, both valves are reseated and leak the analytical null flow
    again (1 %: the spool is still settling by a micrometre, which moves the flows by less)."""
    q = system.null_leakage_analytic() * 6e4
    m = step05.metrics
    assert m["q_null_l_lpm"] == pytest.approx(q, rel=0.01)
    assert m["q_null_r_lpm"] == pytest.approx(q, rel=0.01)
    assert m["q_null_lpm"] == pytest.approx(q, rel=0.01)  # per valve, the larger
    assert m["q_null_total_lpm"] == pytest.approx(2 * q, rel=0.01)


def test_both_valves_shut_at_zero(step05):
    """At the end of the return to X_ref = 0 both closure members sit on their seats
    (gap <= 0: the contact penetration of eq 20), and the spool is back within 5 um (0.5 %
    of the stroke; the integrator is still removing the last micrometre)."""
    h = step05.history()
    w = _window(h, 0.039, 0.040)
    assert h["x_l"][w].max() <= 0.0
    assert h["x_r"][w].max() <= 0.0
    assert abs(step05.metrics["X_null_um"]) < 5.0


def test_holding_valve_slightly_open_at_set_point(step05, system):
    """At X = 0.5 mm the flow force (eq 2) pushes the spool back to the left, so p_l > p_r
    must be held by a slightly open right valve: open, but far from x_max; the left valve
    stays shut."""
    m = step05.metrics
    assert 0.5 < m["x_hold_r_um"] < 0.5 * system.x_max * 1e6
    assert m["x_hold_l_um"] == 0.0
    assert m["dp_hold_bar"] > 0


def test_force_balance_at_held_set_point(step05, system):
    """eq (1) at rest: (p_l - p_r) A_s = F_flow + C v. Inertia M dv/dt is what is left; at the
    end of the hold it is below 0.1 % of the 36 N flow force."""
    h = step05.history()
    w = _window(h, 0.019, 0.020)
    lhs = (h["p_l"][w] - h["p_r"][w]) * system.main_stage.A_s
    rhs = h["F_flow"][w] + system.main_stage.damping * h["v"][w]
    assert np.abs(lhs - rhs).max() < 1e-3 * np.abs(rhs).mean()
    # the flow force itself is eq (2) with (3): 2 C_D^2 b X (p_P - p_T) cos(theta)
    ms, op, oil = system.main_stage, system.operating_point, system.oil
    F = (
        2
        * oil.discharge_coefficient**2
        * ms.slot_width
        * h["X"][w]
        * (op.supply_pressure - op.tank_pressure)
        * math.cos(ms.flow_angle)
    )
    np.testing.assert_allclose(h["F_flow"][w], F, rtol=1e-12)


def test_one_mm_step_reaches_simplified_model_design_point(step1):
    """docs/model.md: at the 1 mm step the active (right) valve's largest opening and the largest
    spool velocity come close to the simplified model's x_max and v_max; 15 % is the brief's
    acceptance band. The largest velocity occurs in the middle of the stroke."""
    m = step1.metrics
    assert m["x_open_max_r_mm"] == pytest.approx(X_MAX_SIMPLIFIED * 1e3, rel=0.15)
    assert m["v_max_mps"] == pytest.approx(V_MAX_DESIGN, rel=0.15)
    h = step1.history()
    rise = h["t"] < 0.02
    k = np.argmax(np.abs(h["v"][rise]))
    assert 0.25e-3 < h["X"][rise][k] < 0.75e-3


def test_mass_balance_of_each_chamber(step1):
    """d(rho V)/dt = rho0 (q0 - qv) integrated: the oil in each node (as volume at rho0,
    V/D(p) with eq 8) changes by exactly the volume in through the fixed orifice minus the
    volume out through the piezo-valve. Both sides come from different states (pressure and
    position vs quadratures), so an error in the pressure law or dV/dt would show; 1e-6 of
    the throughput is far above round-off and far below any modelling error."""
    h = step1.history()
    for side in ("l", "r"):
        dm = h[f"m_{side}"] - h[f"m_{side}"][0]
        net = h[f"V0_{side}"] - h[f"Vv_{side}"]
        throughput = h[f"Vv_{side}"][-1]
        assert np.abs(dm - net).max() < 1e-6 * throughput
        assert np.ptp(dm) > 1e-3 * throughput  # the test has something to balance


def test_mirror_symmetry(system):
    """A step of -s is the mirror image of +s: X -> -X, left <-> right (eqs 1-26 are odd
    in X with the sides swapped; the split, tanh smoothing and Bouc-Wen are odd)."""
    a = simulate(system, StepTest(0.5e-3, hold_time=8e-3, zero_time=4e-3, repeats=1)).history()
    b = simulate(system, StepTest(-0.5e-3, hold_time=8e-3, zero_time=4e-3, repeats=1)).history()
    # 0.2 um on X, 0.05 bar: the tolerance-level difference of two adaptive runs
    np.testing.assert_allclose(b["X"], -a["X"], atol=2e-7)
    np.testing.assert_allclose(b["p_l"], a["p_r"], atol=5e3)
    np.testing.assert_allclose(b["x_l"], a["x_r"], atol=2e-8)


def test_output_split_never_drives_negative(system):
    """Split on the PID output (option): each valve gets max(+-u, 0) (smoothed), never a
    closing voltage; the paper's split on the error does give the non-active valve negative
    drive when u and e differ in sign (after an overshoot)."""
    out = simulate(system.with_(controller__split="output"), StepTest(0.7e-3, repeats=1)).history()
    assert out["Vc_l"].min() > -1e-9 and out["Vc_r"].min() > -1e-9
    err = simulate(system, StepTest(0.7e-3, repeats=1)).history()
    assert min(err["Vc_l"].min(), err["Vc_r"].min()) < -0.05


def test_hysteresis_remnant_fits_the_fail_safe_margin(system):
    """The default Bouc-Wen coefficients leave, after a full 0 -> 100 V -> 0 stroke, a remnant
    force K_dv |n| below the 20 % margin of the fail-safe pre-compression at null
    (k_rb x0 - F_f,rb(p_null)): the reason for their choice (see Pilot.bw_dv)."""
    pl = system.pilot
    adv, b, d = pl.bw_alpha * pl.bw_dv, pl.bw_beta, pl.bw_delta
    V = np.r_[np.linspace(0, 100, 20001), np.linspace(100, 0, 20001)[1:]]
    n = 0.0
    rise = []
    for i in range(1, V.size):
        dV = V[i] - V[i - 1]
        n += adv * dV - b * abs(dV) * n - d * dV * abs(n)
        rise.append(n)
    rise = np.array(rise)
    up, down = rise[:20000], rise[20000:][::-1]
    gap = np.max(up[:-1] - down[1:])
    assert 10.0 <= gap <= 15.0  # % of the 100 V span: the 10-15 % band of piezo actuators
    p_null = system.null_pressure()
    margin = (
        system.bender.k_rb * system.x0
        - (p_null - system.operating_point.tank_pressure) * math.pi * system.d**2 / 4
    )
    assert system.bender.K_dv * abs(rise[-1]) < margin


def test_failed_run_is_data(system):
    """A run that cannot finish returns success=False with the solver's message, no raise."""
    r = simulate(system, StepTest(1e-3, repeats=1), solver=Solver(max_steps=20))
    assert not r.success
    assert "Too many steps" in r.message
    assert r.metrics == {}
    bad = simulate(system.with_(pilot__m0=0.0), StepTest(1e-3, repeats=1))
    assert not bad.success and bad.message


def test_amplifier_slew_and_voltage_limits(system):
    """eq (22): |dV_amp/dt| <= I_max/Cap and |V_amp| <= V_max. With the paper's 1 A the slew
    limit (287 V/ms) is never reached; with 10 mA (2.9 V/ms) it governs the rise, and the
    amplifier output is a ramp at exactly that slope."""
    slow = system.with_(amplifier__I_max=0.01)
    r = simulate(slow, StepTest(1e-3, hold_time=20e-3, zero_time=5e-3, repeats=1))
    h = r.history()
    S = slow.amplifier.slew_rate
    assert np.abs(h["dVa_r"]).max() <= S * (1 + 1e-12)
    ramp = (h["t"] > 1e-3) & (h["t"] < 10e-3)
    np.testing.assert_allclose(np.diff(h["Va_r"][ramp]) / np.diff(h["t"][ramp]), S, rtol=1e-3)
    assert max(np.abs(h["Va_l"]).max(), np.abs(h["Va_r"]).max()) <= slow.amplifier.V_max + 1e-6
    fast = simulate(system, StepTest(1e-3, repeats=1)).history()
    assert np.abs(fast["dVa_r"]).max() < 0.5 * system.amplifier.slew_rate
    assert r.metrics["rise_time_ms"] > 2 * simulate(system, StepTest(1e-3, repeats=1)).metrics["rise_time_ms"]


def test_anti_windup_clamping_freezes_the_integrator(system):
    """'clamping': while the output is saturated and the error drives it further, the
    integral of the error does not move; without anti-windup it integrates the error."""
    test = StepTest(1e-3, hold_time=3e-3, zero_time=1e-3, repeats=1)
    on = simulate(system.with_(controller__anti_windup="clamping"), test).history()
    off = simulate(system, test).history()
    sat = (np.abs(on["u_unsat"]) > system.controller.u_max * 1.01) & (on["t"] < 2e-3)
    assert sat.sum() > 50
    assert np.ptp(on["I_e"][sat]) < 1e-12
    assert np.ptp(off["I_e"][sat]) > 1e-7


def test_annular_gap_hydraulic_diameter_option(system):
    """With the gap's own hydraulic diameter 2(x + r) the seat leakage is transitional
    (p_cr ~ 138 bar at null): the null leakage falls below the turbulent balance of eq (16),
    the only result that moves (reviewer's measurement: -8.6 %)."""
    ann = system.with_(pilot__valve_hydraulic_diameter="annulus")
    assert ann.valve_transition_pressure(ann.A_leak_valve) == pytest.approx(
        system.valve_transition_pressure(system.A_leak_valve) * system.d / system.pilot.r
    )
    a = simulate(system, StepTest(0.5e-3, repeats=1)).metrics
    b = simulate(ann, StepTest(0.5e-3, repeats=1)).metrics
    q = system.null_leakage_analytic() * 6e4
    assert 0.85 * q < b["q_null_l_lpm"] < 0.95 * q
    assert b["rise_time_ms"] == pytest.approx(a["rise_time_ms"], rel=0.01)
