"""Simplified and full model agree on the null leakage (issue 10, item 5), seated or floating.

At null the pressure force (p - p_T) pi d^2/4 on the closure member (eq 18) plus the
hysteresis remnant force K_dv |n| (eqs 23-24) is held by the pre-compression k_rb x0
(eq 17); below that the valve floats off its seat to the opening where the force balance
meets the orifice balance (11), (14), (16). The simplified model solves that balance
(explorer.physics.simplified.null_float_eq11_14_18, through design.evaluate_arrays); the full model
integrates eqs (1)-(26) through a small step and its return to zero. Both are swept over x0
from 0 to beyond the fail-safe value of eq (34), on the paper's stage and on a larger one.

In the floating region the full model's closure members flutter at about 800 Hz against the
pilot chambers (20-55 um peak to peak) instead of resting at the static balance; the mean
leakage of that flutter stays within 7 % of the static balance's.
"""

import dataclasses
import functools
import inspect
import math

import numpy as np
import pandas as pd
import pytest
from helpers.paths import ROOT
from hypothesis import given, settings
from hypothesis import strategies as st

from explorer.inputs.study import load_study
from explorer.physics.constraints import BOUC_WEN_DEFAULTS, REMNANT_VOLTAGE, Stage, evaluate_arrays
from explorer.physics.params import Bender, MainStage, Oil, OperatingPoint
from explorer.physics.simplified import bouc_wen_remnant_eq24, valve_area_eq15_16
from explorer.physics.transient import Pilot, StepTest, simulate, system_from_study
from explorer.physics.transient import model as M
from explorer.physics.transient.paper import CMBR08, paper_study

CMBR05 = Bender("CMBR05", L_max=70e-6, F_b_max=29.0, k_rb=410000.0)

#: (label, study sections, design without x0): the paper's stage and design; an 8 mm spool,
#: 8 mm slot, 0.8 mm stroke at 280 bar with a smaller nozzle and a softer bender
STAGES = {
    "paper 7 mm/210 bar, d 1 mm, CMBR08": (
        dict(main_stage=MainStage(), operating_point=OperatingPoint()),
        dict(A_r0=1e-7, d=1e-3, bender=CMBR08),
    ),
    "8 mm/280 bar, d 0.7 mm, CMBR05": (
        dict(
            main_stage=MainStage(spool_diameter=8e-3, slot_width=8e-3, max_stroke=0.8e-3),
            operating_point=OperatingPoint(supply_pressure=280e5, tank_pressure=1e5),
        ),
        dict(A_r0=0.15e-6, d=0.7e-3, bender=CMBR05),
    ),
}
SMALL_STEP = 0.1  # of the stroke


def _stage(sections, remnant_voltage):
    return Stage(
        sections["main_stage"], sections["operating_point"], Oil(), 1e-6, 1.2, remnant_voltage=remnant_voltage
    )


def _simplified(stage, design, x0):
    b = design["bender"]
    o = evaluate_arrays(stage, design["A_r0"], design["d"], b.L_max, b.F_b_max, b.k_rb, x0)
    return o


@pytest.mark.parametrize("hysteresis", [False, True], ids=["no hysteresis", "Bouc-Wen"])
@pytest.mark.parametrize("label", list(STAGES))
def test_simplified_null_leakage_matches_full_model(label, hysteresis):
    """q_null of the simplified model within 10 % of the full model's after a return to zero
    from a 10 %-of-stroke step, for x0 from 0 (floating wide open) to 1.3x the fail-safe value
    (seated). The remnant force of the simplified model is the Bouc-Wen remnant of eq (24)
    over the drive this test made (0 -> its largest amplifier voltage -> 0, one cycle), the
    one input the simplified model cannot know; with the hysteresis off it is zero."""
    sections, design = STAGES[label]
    study = paper_study(**sections, pilot=Pilot(hysteresis=hysteresis))
    stage0 = _stage(sections, 0.0)
    x0_fs = float(stage0.x0_failsafe(design["d"], design["bender"].k_rb))
    x_max = float(_simplified(stage0, design, x0_fs)["x_max"])
    test = StepTest(SMALL_STEP * sections["main_stage"].max_stroke, repeats=1)
    floating = 0
    worst = 0.0
    for x0 in np.linspace(0.0, 1.3 * x0_fs, 9):
        system = system_from_study(study, x0=float(x0), x_max=x_max, **design)
        r = simulate(system, test)
        assert r.success, r.message
        swing = float(np.abs(r.Y[:, [M.IVAL, M.IVAR]]).max())
        pl = system.pilot
        n = (
            bouc_wen_remnant_eq24(pl.bw_alpha * pl.bw_dv, pl.bw_beta, pl.bw_delta, swing, cycles=1)
            if hysteresis
            else 0.0
        )
        o = _simplified(_stage(sections, abs(n)), design, x0)
        q_full = r.metrics["q_null_lpm"]
        q_simple = float(o["q_null"]) * 6e4
        floating += float(o["x_null"]) > 0
        worst = max(worst, abs(q_simple / q_full - 1))
        print(f"{label} x0 {x0 * 1e6:6.1f} um: simplified {q_simple:.4f}, full {q_full:.4f} L/min")
        assert q_simple == pytest.approx(q_full, rel=0.10), (
            f"x0 = {x0 * 1e6:.1f} um: simplified {q_simple:.4f} L/min (x_null {float(o['x_null']) * 1e6:.2f} um), "
            f"full {q_full:.4f} L/min (x {r.metrics['x_null_l_um']:.2f}/{r.metrics['x_null_r_um']:.2f} um)"
        )
    assert floating >= 4  # the sweep covers the floating region, not only seated valves


def test_seated_valve_leaks_the_series_orifice_flow():
    """Above the floating limit x_null = 0 and q_null is eq (11)-(16) in series (the old
    seated formula), for the paper's design with its fail-safe x0 and the default remnant."""
    o = evaluate_arrays(Stage(), 1e-7, 1e-3, 115e-6, 39.0, 340e3, 5.793e-5)
    assert float(o["x_null"]) == 0.0
    assert float(o["q_null"]) == pytest.approx(float(o["q_null_seated"]), rel=1e-9)
    assert float(o["q_null"]) * 6e4 == pytest.approx(0.02923, abs=5e-5)


def test_floating_limit_is_the_force_balance():
    """The valve lifts exactly where k_rb x0 = (p_null - p_T) pi d^2/4 + K_dv |n|: just below
    that x0 it is open, just above it seated (paper's stage, default remnant)."""
    stage = Stage()
    op = stage.operating_point
    A_r0, d, k, F = 1e-7, 1e-3, 340e3, 39.0
    A_lv = math.pi * d * 1e-6
    p = (A_r0**2 * op.supply_pressure + A_lv**2 * op.tank_pressure) / (A_r0**2 + A_lv**2)
    x0_lift = ((p - op.tank_pressure) * math.pi * d * d / 4 + F / 100.0 * REMNANT_VOLTAGE) / k
    o = evaluate_arrays(stage, A_r0, d, 115e-6, F, k, np.array([x0_lift * 0.999, x0_lift * 1.001]))
    assert o["x_null"][0] > 0.0 and o["x_null"][1] == 0.0
    # the opening just below the limit is small and the balance holds there
    x = o["x_null"][0]
    assert 0 < x < 0.01 * x0_lift


def test_minimum_x0_design_leaks_like_the_full_model():
    """Issue 10: with x0 = 0 the paper's stage tabulated 0.029 L/min while the full model leaks
    0.6 L/min per valve; the simplified model now reports the floating valve's leakage."""
    o = evaluate_arrays(Stage(), 1e-7, 1e-3, 115e-6, 39.0, 340e3, 0.0)
    assert 0.55 < float(o["q_null"]) * 6e4 < 0.75
    assert 20e-6 < float(o["x_null"]) < 40e-6


def test_default_remnant_is_the_bouc_wen_of_the_full_model_defaults():
    """REMNANT_VOLTAGE comes from eq (24) with the full model's default coefficients over the
    largest drive, 0 -> V_max -> 0 three times; a single drive gives the value
    Pilot.bw_dv's documentation quotes (-7.8 V first stroke, -8.0 V repeated)."""
    pl = Pilot()
    assert BOUC_WEN_DEFAULTS["alpha_dv"] == pytest.approx(pl.bw_alpha * pl.bw_dv)
    assert BOUC_WEN_DEFAULTS["beta"] == pl.bw_beta and BOUC_WEN_DEFAULTS["delta"] == pl.bw_delta
    one = bouc_wen_remnant_eq24(0.24, 0.012, 0.012, 100.0, cycles=1)
    assert one == pytest.approx(-7.75, abs=0.05)
    assert REMNANT_VOLTAGE == pytest.approx(8.0, abs=0.05)
    # closed form of one 0 -> V -> 0 drive for beta = delta = b (dn/dV = a - 2 b n rising,
    # a while n > 0 falling, a + 2 b n once n < 0): independent check of the integration
    a, b, V = 0.24, 0.012, 100.0
    n_top = a / (2 * b) * (1 - math.exp(-2 * b * V))
    V_zero = V - n_top / a  # where n crosses 0 on the way down
    n_end = -a / (2 * b) * (1 - math.exp(-2 * b * V_zero))
    assert one == pytest.approx(n_end, abs=2e-3)


def test_valve_area_smooth_bore_limit_within_its_bound():
    """The p-norm smooth minimum of curtain pi d (x + r) and bore pi d^2/4 is never above the
    hard minimum and at most 2^(-1/16) = 4.2 % below it (where they are equal), and the
    simplified and the full model use the same formula."""
    d, r = 0.45e-3, 1e-6
    x = np.linspace(0.0, d, 2001)
    A = valve_area_eq15_16(x, d, r)
    hard = np.minimum(math.pi * d * (x + r), math.pi * d * d / 4)
    assert (A <= hard * (1 + 1e-12)).all()
    assert (A >= hard * 2 ** (-1 / 16) * (1 - 1e-12)).all()
    assert (A / hard).min() == pytest.approx(2 ** (-1 / 16), abs=1e-3)  # reached where x + r = d/4
    for xi in (0.0, 30e-6, d / 4, 0.3e-3):
        assert M.valve_area(xi, d, r, False, 16.0) == pytest.approx(
            float(valve_area_eq15_16(xi, d, r)), rel=1e-12
        )
    # far below the bore (the paper's x_max, A_c/A_n = 0.22) it is the curtain area to 1e-9
    assert M.valve_area(54.06e-6, 1e-3, r, False, 16.0) == pytest.approx(math.pi * 1e-3 * 55.06e-6, rel=1e-9)


def test_floating_valve_flutter_is_not_numerics():
    """With x0 = 0 the paper's closure members flutter at null (about 800 Hz, 50 um peak to
    peak, near the bender's own m0/k_rb frequency of 656 Hz) rather than rest at the static
    balance: tolerances 100x tighter, a 4x smaller largest step and half the output step give
    the same frequency, amplitude (5 %) and mean leakage (2 %)."""
    from explorer.physics.transient import Solver
    from explorer.physics.transient.paper import paper_system

    system = paper_system().with_(x0=0.0)
    out = []
    for sol in (None, Solver(rtol=1e-6, atol=1e-7, max_step=2.5e-5, output_step=5e-6)):
        r = simulate(system, StepTest(0.1e-3, repeats=1), solver=sol)
        h = r.history()
        z = h["t"] > h["t"][-1] - 5e-3
        x = h["x_l"][z]
        crossings = np.nonzero(np.diff(np.sign(x - 0.5 * (x.max() + x.min()))))[0]
        out.append((crossings.size / 2 / 5e-3, np.ptp(x), r.metrics["q_null_lpm"]))
    (f1, a1, q1), (f2, a2, q2) = out
    assert 700 < f1 < 900 and f2 == pytest.approx(f1, rel=0.05)
    assert a1 > 30e-6 and a2 == pytest.approx(a1, rel=0.05)
    assert q2 == pytest.approx(q1, rel=0.02)


def test_the_simplified_remnant_follows_the_studys_hysteresis():
    """Both models describe one valve: the simplified null leakage's remnant is eq (24) with the
    study's [pilot] Bouc-Wen coefficients (none with hysteresis off), the default 7.99 V with
    the defaults; a wider loop leaks more at null."""
    study = load_study(ROOT / "studies" / "paper.toml")
    assert study.stage().remnant_voltage == pytest.approx(REMNANT_VOLTAGE, rel=1e-12)
    wide = study.replace(pilot={"bw_dv": 0.29})
    assert wide.stage().remnant_voltage == pytest.approx(
        abs(bouc_wen_remnant_eq24(0.29, 0.012, 0.012, 100.0, 3))
    )
    assert study.replace(pilot={"hysteresis": False}).stage().remnant_voltage == 0.0
    args = dict(A_r0=1e-7, d=0.8e-3, L_max=115e-6, F_b_max=39.0, k_rb=340000.0)
    q = [
        evaluate_arrays(s.stage(), x0=float(s.stage().x0_failsafe(0.8e-3, 340000.0)), **args)["q_null"]
        for s in (study.replace(pilot={"hysteresis": False}), study, wide)
    ]
    assert q[0] <= q[1] <= q[2] and q[2] > q[0]


@settings(max_examples=300, deadline=None)
@given(
    gap=st.floats(0.0, 5e-3),
    d=st.floats(0.1e-3, 3e-3),
    p=st.sampled_from([1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0]),
)
def test_full_model_valve_area_is_the_p_norm_of_its_docstring(gap, d, p):
    """The full model's bore limit computes (1 + (A_c/A_n)^p)^(-1/p) by squarings and square roots
    when p is a power of two (its default 16): the same value as the two powers, to rounding,
    from far below the bore to far above it."""
    r = 1e-6
    Ac = math.pi * d * (gap + r)
    An = math.pi * d * d / 4
    expected = Ac * (1.0 + (Ac / An) ** p) ** (-1.0 / p)
    assert M.valve_area(gap, d, r, False, p) == pytest.approx(expected, rel=1e-13, abs=1e-300)


#: a 5 mm spool, 6 mm slot, 0.6 mm stroke stage at 280 bar with a CMBR05, A_r0 0.06 mm² and
#: d 0.8 mm: floating at null after motion at x0 10-30 µm, seated at 50 µm
SMALL_STAGE = {
    "main_stage": {"spool_diameter": "5 mm", "slot_width": "6 mm", "max_stroke": "0.6 mm"},
    "operating_point": {"supply_pressure": "280 bar"},
}


@pytest.mark.parametrize("x0_um", [10.0, 20.0, 30.0, 50.0])
def test_null_leakage_at_the_tests_own_drive_matches_full_model(x0_um):
    """After the study's largest step (the whole 0.6 mm stroke, the study's step_repeats
    repeats), the simplified null leakage with the remnant of eq (24) after that test's own
    drive (explorer.analysis.designs.drive_remnant, from the full model's V_amp_max_V) is
    within 10 % of the full model's, on the last repeat and on the worst; the valve floats at
    10-30 um and is seated at 50 um in both models; the bound the ranking uses (drives to
    min(V_max, K_a u_max)) is never below the drive figure."""
    from explorer.analysis.designs.drive_remnant import drive_columns
    from explorer.api import evaluate, simulate

    study = load_study(ROOT / "studies" / "paper.toml").replace(**SMALL_STAGE)
    design = dict(A_r0=0.06e-6, d=0.8e-3, bender="CMBR05", x0=x0_um * 1e-6)
    reps = int(study.tests.step_repeats)
    r = simulate(study, design, StepTest(0.6e-3, repeats=reps))
    assert r.success, r.message
    V = r.metrics["V_amp_max_V"]
    assert 20.0 < V < 1.01 * study.amplifier.V_max  # the loop drives less than it can command
    rec = evaluate(study, **design)
    row = {
        "bender": "CMBR05",
        "A_r0_mm2": 0.06,
        "d_mm": 0.8,
        "x0_mm": x0_um * 1e-3,
        "q_null_lpm": rec["q_null_lpm"],
    }
    out = drive_columns(
        study, pd.DataFrame([{**row, "repeats_at_0.6mm": reps, "V_amp_max_V_at_0.6mm": V}])
    ).iloc[0]
    assert out["drive_test"] == "0.6mm"
    q_drive = float(out["q_null_drive_lpm"])
    q_last, q_worst = r.metrics["q_null_lpm"], r.metrics["q_null_lpm_worst"]
    print(
        f"x0 {x0_um:.0f} um: drive {V:.1f} V, |n| {out['remnant_drive_V']:.2f} V; simplified "
        f"{q_drive:.4f} (bound {rec['q_null_lpm']:.4f}), full {q_last:.4f} (worst repeat {q_worst:.4f}) L/min"
    )
    assert q_drive == pytest.approx(q_last, rel=0.10)
    assert q_drive == pytest.approx(q_worst, rel=0.10)
    floats = x0_um < 40.0
    assert (out["x_null_drive_um"] > 0) == floats
    assert (max(r.metrics["x_null_l_um"], r.metrics["x_null_r_um"]) > 0.1) == floats
    assert rec["q_null_lpm"] >= q_drive * (1 - 1e-12)


def test_drive_columns_at_the_bound_are_the_rankings_figures():
    """At the drive the ranking assumes (min(V_max, K_a u_max) = 100 V, or above it: the loop
    cannot command more) the drive columns repeat the simplified q_null_lpm; a smaller drive
    leaves a smaller remnant and a floating valve leaks less; the drive is the largest step
    test's (a sine's and a band's columns do not count), every test's when there is no step;
    no measured drive or a bender outside the catalog gives NaN."""
    from explorer.analysis.designs.drive_remnant import drive_columns
    from explorer.api import evaluate

    study = load_study(ROOT / "studies" / "paper.toml")
    design = dict(A_r0=1e-7, d=1e-3, bender="CMBR08", x0=20e-6)  # floats at null after motion
    rec = evaluate(study, **design)
    assert rec["x_null_um"] > 0
    base = {"bender": "CMBR08", "A_r0_mm2": 0.1, "d_mm": 1.0, "x0_mm": 0.02, "q_null_lpm": rec["q_null_lpm"]}
    step = {"repeats_at_1mm": 3, "repeats_at_0.3mm": 3, "V_amp_max_V_at_0.3mm": 20.0}
    rows = [
        {
            **base,
            **step,
            "V_amp_max_V_at_1mm": v,
            "V_amp_max_V_at_50Hz": 99.0,
            "V_amp_max_V_at_1mm_max": 500.0,
        }
        for v in (100.0, 150.0, 50.0, float("nan"))
    ]
    rows.append({**base, "V_amp_max_V_at_50Hz": 50.0, "V_amp_max_V_at_100Hz": 40.0})  # sines only
    rows.append({**base, "bender": "NOT_A_BENDER", **step, "V_amp_max_V_at_1mm": 50.0})
    out = drive_columns(study, pd.DataFrame(rows))
    q = out["q_null_drive_lpm"].to_numpy()
    assert q[0] == pytest.approx(rec["q_null_lpm"], rel=1e-12)
    assert q[1] == pytest.approx(q[0], rel=1e-12)  # clipped to what the loop can command
    assert q[2] < q[0] and out["remnant_drive_V"].iloc[2] < out["remnant_drive_V"].iloc[0]
    assert (
        out["V_drive_max_V"].iloc[2] == 50.0 and out["drive_test"].iloc[2] == "1mm"
    )  # not the sine, not the band
    assert out["V_drive_max_V"].iloc[3] == 20.0 and out["drive_test"].iloc[3] == "0.3mm"  # 1mm's drive is NaN
    assert out["drive_test"].iloc[4] == "50Hz" and q[4] == pytest.approx(q[2], rel=1e-12)
    assert np.isnan(q[5]) and out["drive_test"].iloc[5] == ""


def test_drive_figure_with_dead_band_compensation_is_an_upper_estimate():
    """A controller with dead-band compensation holds a standing offset at null that pushes
    the valve open as the remnant does; the drive figure adds it and stays at or above the full
    model's null leakage after the step: an upper estimate, since the loop moves at null and
    unwinds part of the remnant (here the full model keeps the valve seated while the balance
    with the offset lifts it). The paper's design with a pid+dbc controller (the gains of one
    tuning of the paper study)."""
    from explorer.analysis.designs.drive_remnant import drive_columns
    from explorer.analysis.designs.full_model import design_system
    from explorer.api import evaluate

    study = load_study(ROOT / "studies" / "paper.toml")
    design = {"A_r0": "0.1 mm^2", "d": "1 mm", "bender": "CMBR08", "x0": "fail-safe"}
    _, _, system = design_system(study, design)
    system = system.with_(
        controller__structure="pid+dbc",
        controller__anti_windup="clamping",
        controller__K_p=11056.3,
        controller__K_I=611287.0,
        controller__K_D=10.678,
        controller__filter_coefficient=15794.9,
    )
    off = system.compensation_offset() * system.amplifier.K_a
    assert 1.0 < off < 5.0  # g = 0.25 of a dead band of about 8 V
    reps = int(study.tests.step_repeats)
    r = simulate(system, StepTest(1e-3, repeats=reps))
    assert r.success, r.message
    rec = evaluate(study, **design)
    row = {
        "rank": 7,
        "bender": "CMBR08",
        "A_r0_mm2": 0.1,
        "d_mm": 1.0,
        "x0_mm": rec["x0_mm"],
        "q_null_lpm": rec["q_null_lpm"],
        "repeats_at_1mm": reps,
        "V_amp_max_V_at_1mm": r.metrics["V_amp_max_V"],
    }
    with_off = drive_columns(study, pd.DataFrame([row]), {7: off}).iloc[0]
    without = drive_columns(study, pd.DataFrame([row])).iloc[0]
    assert with_off["V_offset_null_V"] == pytest.approx(off) and without["V_offset_null_V"] == 0.0
    q_full = r.metrics["q_null_lpm_worst"]
    print(
        f"offset {off:.2f} V: with {with_off['q_null_drive_lpm']:.4f}, without {without['q_null_drive_lpm']:.4f}, full {q_full:.4f}"
    )
    assert with_off["q_null_drive_lpm"] >= q_full * (1 - 1e-3)
    assert with_off["q_null_drive_lpm"] > without["q_null_drive_lpm"]


#: two floating designs of the paper study with the controllers one tuning gave them
#: (bender, A_r0 mm², d mm, x0 mm, structure, K_p V/mm, K_I V/(mm s), K_D V s/mm, N 1/s)
TUNED_FLOATING = {
    "CMBR08 pid+ci+dbc": ("CMBR08", 0.0925, 0.71, 0.03375, "pid+ci+dbc", 15.523, 791.16, 0.016590, 27217.0),
    "CMBR07 pid+dbc": ("CMBR07", 0.4, 0.5, 0.07035, "pid+dbc", 8.2024, 1322.55, 0.0080429, 19307.7),
}


#: a design of the paper study whose loop ripples across lift-off at null (1.4 µm peak to peak
#: in the study's run, its tuned controller): the balance at the mean bender state seats it,
#: the full model lifts it within the window
RIPPLING = {
    "CMBR07 pid+ci+dbc rippling": (
        "CMBR07",
        0.3875,
        0.54,
        0.082055,
        "pid+ci+dbc",
        5.410225,
        831.62993,
        0.0053280,
        11044.698,
    ),
}


@functools.cache
def _tuned_floating_run(label):
    """(paper study, full-model system, result) of a :data:`TUNED_FLOATING` design with its
    controller through a 1 mm step test with the study's repeats: run once for the tests that
    read it."""
    from explorer.analysis.designs.full_model import design_system

    bender, A, d, x0, structure, kp, ki, kd, N = {**TUNED_FLOATING, **RIPPLING}[label]
    study = load_study(ROOT / "studies" / "paper.toml")
    design = {"A_r0": f"{A} mm^2", "d": f"{d} mm", "bender": bender, "x0": f"{x0} mm"}
    _, _, system = design_system(study, design)
    system = system.with_(
        controller__structure=structure,
        controller__anti_windup="clamping",
        controller__K_p=kp * 1e3,
        controller__K_I=ki * 1e3,
        controller__K_D=kd * 1e3,
        controller__filter_coefficient=N,
    )
    r = simulate(system, StepTest(1e-3, repeats=int(study.tests.step_repeats)))
    assert r.success, r.message
    return study, system, r


@pytest.mark.parametrize("label", list(TUNED_FLOATING))
def test_balance_with_the_full_models_bender_state_at_null_matches_it(label):
    """The static balance of eqs (11), (14), (16)-(18) is right; what it cannot know is the
    bender's state at null. Given the full model's own V_amp - n there (eq 23: the bender
    force K_dv (V_amp - n); the mean over the last 5 ms of a 1 mm step test), it reproduces the
    full model's null leakage of each valve within 3 %, for two designs that float at null
    under a tuned controller with dead-band compensation. The loop leaves a remnant below eq
    (24)'s estimate and holds the two amplifiers at different voltages, which is why the drive
    figure with the offset is an upper estimate."""
    bender, A, d, x0 = TUNED_FLOATING[label][:4]
    study, _system, r = _tuned_floating_run(label)
    h = r.history()
    window = h["t"] >= h["t"][-1] - 5e-3
    b = study.catalog[bender]
    lifted = 0
    for side in ("l", "r"):
        v_eff = float(np.mean(h[f"Va_{side}"][window] - h[f"n_{side}"][window]))
        stage = dataclasses.replace(study.stage(), remnant_voltage=v_eff)
        o = evaluate_arrays(stage, A * 1e-6, d * 1e-3, b.L_max, b.F_b_max, b.k_rb, x0 * 1e-3)
        q_full = r.metrics[f"q_null_{side}_lpm"]
        lifted += r.metrics[f"x_null_{side}_um"] > 0.1
        print(
            f"{label} {side}: V_amp - n = {v_eff:.2f} V; balance {float(o['q_null']) * 6e4:.4f}, full {q_full:.4f} L/min"
        )
        assert float(o["q_null"]) * 6e4 == pytest.approx(q_full, rel=0.03)
    assert lifted >= 1  # a floating case, not two seated valves


def _bouc_wen_along(path, alpha_dv, beta, delta, n=0.0, steps=400):
    """n [V] of eq (24) integrated in V_amp (rate-independent) along the piecewise-linear
    voltage path ``path`` [V], from ``n``: an independent computation, explicit steps."""
    for a, b in zip(path[:-1], path[1:]):
        dv = (b - a) / steps
        for _ in range(steps):
            n += alpha_dv * dv - beta * abs(dv) * n - delta * dv * abs(n)
    return n


def _turning_points(v, band):
    """``v``'s first sample, each extreme where it reverses by more than ``band``, its last."""
    pts, trend, ext = [float(v[0])], 0, float(v[0])
    for x in map(float, v[1:]):
        if trend == 0:
            if abs(x - pts[0]) > band:
                trend, ext = (1 if x > pts[0] else -1), x
        elif (x - ext) * trend > 0:  # further the same way
            ext = x
        elif abs(x - ext) > band:  # a reversal
            pts.append(ext)
            trend, ext = -trend, x
    return pts + [ext, float(v[-1])]


@pytest.mark.parametrize("label", list(TUNED_FLOATING))
def test_the_remnant_at_null_is_eq24_along_the_loops_own_voltage_path(label):
    """Why the drive figure of a compensated design is an estimate and cannot be made exact from
    summary figures: the full model's hysteresis state at null is eq (24) along the voltage path
    its loop drove each amplifier through. Integrated independently along that path's turning
    points (reversals of more than 0.5 V), eq (24) gives each bender's n at the end within
    0.05 V of the full model's (under 1 % of it). Along a path made of each amplifier's largest and
    smallest voltage alone, repeated, it misses by 0.9-1.5 V on the pid+ci+dbc design, whose
    loop holds the set point through minor loops that count, and by under 0.1 V on the pid+dbc
    one: which summary figures would do depends on the loop, and only the full model knows its
    path."""
    structure = TUNED_FLOATING[label][4]
    study, system, r = _tuned_floating_run(label)
    reps = int(study.tests.step_repeats)
    h = r.history()
    pl = system.pilot
    coef = (pl.bw_alpha * pl.bw_dv, pl.bw_beta, pl.bw_delta)
    misses = []
    for side in ("l", "r"):
        Va, n = h[f"Va_{side}"], h[f"n_{side}"]
        assert abs(Va[0]) > 0.5  # compensated: the amplifiers start at the offset, not at 0 V
        # the virgin rise 0 -> Va(0) that the initial state assumes, then the path itself
        along = _bouc_wen_along([0.0, *_turning_points(Va, 0.5)], *coef)
        assert _bouc_wen_along([0.0, float(Va[0])], *coef) == pytest.approx(n[0], abs=1e-3)
        print(f"{label} {side}: eq (24) along the path {along:.3f} V, full model {n[-1]:.3f} V")
        assert along == pytest.approx(n[-1], abs=0.05)
        extremes = [0.0, float(Va[0])] + [float(Va.max()), float(Va.min())] * reps + [float(Va[-1])]
        misses.append(abs(_bouc_wen_along(extremes, *coef) - n[-1]))
    print(label, "extremes-only path misses n at null by", [f"{m:.3f} V" for m in misses])
    if structure == "pid+ci+dbc":  # its loop holds the set point through minor loops that count
        assert max(misses) > 0.5, misses


@pytest.mark.parametrize("label", [*TUNED_FLOATING, *RIPPLING])
def test_the_balance_along_the_loops_state_at_null_is_the_full_models_leakage(label):
    """``q_null_loop_lpm`` (:func:`loop_null_leakage`): the static balance at each sample of the
    bender state the full model's loop left at null (V_amp - n over the null window of the
    stored history), averaged, is within 10 % of the full model's null leakage after the step,
    on designs with dead-band compensation that float (the drive figure reads them as an upper
    estimate). On the rippling one the balance at the mean state alone misses by more than
    10 %: the loop lifts the valve intermittently, and the averaging is what catches it. The
    steady voltage V_eq leaks the same through the ranking's own balance (evaluate_arrays with
    that remnant), which is what the yield's samples take."""
    from explorer.analysis.designs.drive_remnant import NULL_WINDOW_S, loop_null_leakage, null_window_state
    from explorer.physics.transient.metrics import step_metrics

    bender, A, d, x0 = {**TUNED_FLOATING, **RIPPLING}[label][:4]
    assert inspect.signature(step_metrics).parameters["average_time"].default == NULL_WINDOW_S
    study, _system, r = _tuned_floating_run(label)
    b = study.catalog[bender]
    V_l, V_r = null_window_state(r.to_frame())
    q, x, v_eq = loop_null_leakage(study.stage(), b, A * 1e-6, d * 1e-3, x0 * 1e-3, V_l, V_r)
    q_full = r.metrics["q_null_lpm"]

    def steady(V):  # the ranking's own balance with a steady bender voltage V [V]
        stage = dataclasses.replace(study.stage(), remnant_voltage=max(V, 0.0))
        return float(
            evaluate_arrays(stage, A * 1e-6, d * 1e-3, b.L_max, b.F_b_max, b.k_rb, x0 * 1e-3)["q_null"]
        )

    mean_state = max(steady(float(np.mean(V))) for V in (V_l, V_r))
    print(
        f"{label}: loop {q * 6e4:.4f}, mean state {mean_state * 6e4:.4f}, full {q_full:.4f} L/min; V_eq {v_eq:.3f} V"
    )
    assert q * 6e4 == pytest.approx(q_full, rel=0.10)
    assert steady(v_eq) == pytest.approx(q, rel=1e-6)
    if label in RIPPLING:
        assert x > 0.0 and abs(mean_state * 6e4 / q_full - 1) > 0.10


def test_drive_columns_take_the_loops_state_from_the_history_they_are_given():
    """With a ``null_state`` function the drive columns add the loop's figures of
    :func:`loop_null_leakage`; a row it has no history for gets NaN there and keeps the drive
    figures."""
    from explorer.analysis.designs.drive_remnant import drive_columns, loop_null_leakage

    label = next(iter(RIPPLING))
    bender, A, d, x0 = RIPPLING[label][:4]
    study, _system, r = _tuned_floating_run(label)
    frame = r.to_frame()
    rows = pd.DataFrame(
        [
            {
                "rank": k,
                "bender": bender,
                "A_r0_mm2": A,
                "d_mm": d,
                "x0_mm": x0,
                "q_null_lpm": 0.02,
                "repeats_at_1mm": 3,
                "V_amp_max_V_at_1mm": r.metrics["V_amp_max_V"],
                "history_at_1mm": h,
            }
            for k, h in ((1, "run.npz"), (2, ""))
        ]
    )
    calls = []

    def state(row, test):
        calls.append((row["rank"], test))
        if not row["history_at_" + test]:
            return None
        t = frame["t_ms"].to_numpy()
        w = t >= t[-1] - 5.0
        return tuple((frame[f"V_amp_{s}_V"] - frame[f"n_{s}_V"]).to_numpy()[w] for s in "lr")

    out = drive_columns(study, rows, None, state)
    assert calls == [(1, "1mm"), (2, "1mm")]
    want = loop_null_leakage(
        study.stage(), study.catalog[bender], A * 1e-6, d * 1e-3, x0 * 1e-3, *state(rows.iloc[0], "1mm")
    )
    assert out["q_null_loop_lpm"].iloc[0] == pytest.approx(want[0] * 6e4, rel=1e-12)
    assert out["V_null_loop_V"].iloc[0] == pytest.approx(want[2], rel=1e-12)
    assert np.isnan(out["q_null_loop_lpm"].iloc[1]) and np.isfinite(out["q_null_drive_lpm"].iloc[1])


def test_the_runs_stored_history_gives_the_loops_state_or_nothing(tmp_path):
    """The pipeline reads the bender state at null from the drive test's stored history (the
    bytes a run writes): the last ``window`` of V_amp - n, as from the result itself; a row
    with no history, a missing file, a truncated one or one without the columns gives None
    (the loop's columns NaN, the run goes on), never an exception."""
    from explorer.analysis.designs.drive_remnant import null_window_state
    from explorer.pipeline.stages import _stored_null_state
    from explorer.pipeline.tasks import _history_bytes

    _study, _system, r = _tuned_floating_run(next(iter(RIPPLING)))
    (tmp_path / "histories").mkdir()
    data = _history_bytes(r)
    (tmp_path / "histories" / "run.npz").write_bytes(data)
    (tmp_path / "histories" / "cut.npz").write_bytes(data[: len(data) // 2])
    (tmp_path / "histories" / "empty.npz").write_bytes(b"")
    np.savez(tmp_path / "histories" / "short.npz", t_ms=r.t * 1e3)
    state = _stored_null_state(tmp_path, 3e-3)
    V_l, V_r = state({"history_at_1mm": "histories/run.npz"}, "1mm")
    h = r.history()
    w = h["t"] >= h["t"][-1] - 3e-3
    assert V_l.size == int(w.sum()) > 10
    assert np.allclose(V_l, (h["Va_l"] - h["n_l"])[w], rtol=1e-12, atol=1e-12)
    assert np.allclose(V_r, (h["Va_r"] - h["n_r"])[w], rtol=1e-12, atol=1e-12)
    assert null_window_state(r.to_frame())[0].size > V_l.size  # the default window, 5 ms
    for name in ("", "histories/none.npz", "histories/cut.npz", "histories/empty.npz", "histories/short.npz"):
        assert state({"history_at_1mm": name}, "1mm") is None, name
    assert state({}, "1mm") is None
