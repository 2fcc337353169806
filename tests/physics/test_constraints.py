"""Invariants of the simplified model and the constraints (explorer.physics.constraints:
Stage, evaluate_arrays), as hypothesis properties."""

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

import explorer
from explorer.physics.constraints import BIT, Stage, evaluate_arrays

STAGE = Stage()
A_star = STAGE.A_r0_min
areas = st.floats(min_value=A_star * 1.001, max_value=2e-6)
diams = st.floats(min_value=0.1e-3, max_value=3e-3)


@given(areas, diams, diams)
def test_x_max_times_d_independent_of_d(A_r0, d1, d2):
    o = evaluate_arrays(STAGE, A_r0, np.array([d1, d2]), 115e-6, 39, 340e3, 0.0)
    np.testing.assert_allclose(o["x_max"][0] * d1, o["x_max"][1] * d2, rtol=1e-12)


@given(areas, areas)
def test_qvr_max_increases_with_A_r0(a1, a2):
    """Never decreasing, and strictly increasing where the areas differ by more than the rounding
    of the computation (two areas one ulp apart can give the same flow: hypothesis found one)."""
    q = STAGE.ar0_quantities(np.array([a1, a2]))[2]
    lo, hi = (q[0], q[1]) if a1 <= a2 else (q[1], q[0])
    assert lo <= hi
    if abs(a1 - a2) > 1e-9 * max(a1, a2):
        assert lo < hi


@given(st.floats(min_value=1e-9, max_value=2e-6))
def test_operating_point_exists_exactly_above_threshold(A_r0):
    ok = bool(STAGE.ar0_quantities(A_r0)[4])
    assert ok == (A_r0 > A_star) or abs(A_r0 / A_star - 1) < 1e-9


@given(
    areas,
    diams,
    st.floats(1e-6, 300e-6),
    st.floats(1e-6, 300e-6),
    st.floats(0, 100e-6),
    st.floats(1, 60),
    st.floats(0.05e6, 2e6),
)
def test_more_free_stroke_never_hurts(A_r0, d, L1, L2, x0, F, k):
    lo, hi = sorted((L1, L2))
    o = evaluate_arrays(STAGE, A_r0, d, np.array([lo, hi]), F, k, x0)
    # a design feasible with the shorter stroke is feasible with the longer one
    assert not (o["feasible"][0] and not o["feasible"][1])
    assert o["stroke_margin"][1] >= o["stroke_margin"][0]


@given(
    areas,
    diams,
    st.floats(0, 100e-6),
    st.floats(0, 100e-6),
    st.floats(1e-6, 300e-6),
    st.floats(1, 60),
    st.floats(0.05e6, 2e6),
)
def test_pre_compression_trades_stroke_for_force(A_r0, d, xa, xb, L, F, k):
    lo, hi = sorted((xa, xb))
    o = evaluate_arrays(STAGE, A_r0, d, L, F, k, np.array([lo, hi]))
    assert o["stroke_margin"][1] <= o["stroke_margin"][0]
    assert o["force_margin"][1] >= o["force_margin"][0]
    bits = o["violated_bits"]
    # more x0 never cures a stroke violation, never causes a force violation
    assert not (bits[0] & BIT["stroke"] and not bits[1] & BIT["stroke"])
    assert not (bits[1] & BIT["force"] and not bits[0] & BIT["force"])


@given(areas, diams)
def test_normalised_margins_agree_with_physical_margins(A_r0, d):
    o = evaluate_arrays(STAGE, A_r0, d, 115e-6, 39.0, 340e3, 30e-6)
    assert (o["g_stroke"] <= 0) == (o["stroke_margin"] >= 0)
    assert (o["g_force"] <= 0) == (o["force_margin"] >= 0)
    assert (o["g_meter"] < 0) == (o["meter_ratio"] > 1)


def test_no_operating_point_is_infeasible_with_reason_not_nan():
    o = evaluate_arrays(STAGE, 0.5 * A_star, 1e-3, 115e-6, 39, 340e3, 0.0)
    assert not o["feasible"] and o["violated_bits"] & BIT["operating_point"]
    study = explorer.default_study()
    rec = explorer.evaluate(study, A_r0=0.5 * A_star, d=1e-3, bender="CMBR08")
    assert rec["feasible"] is False and "operating_point" in rec["violated"]
