"""Invariants of the simplified model, the constraints, the sweep kernel and the ranking."""

import dataclasses

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

import explorer
from explorer.analysis.survey.grid_sweep import build_grid, sweep
from explorer.analysis.survey.ranking import pareto_rank
from explorer.inputs.study import Range
from explorer.physics.constraints import BIT, CONSTRAINTS, Stage, evaluate_arrays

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
    q = STAGE.ar0_quantities(np.array([a1, a2]))[2]
    assert (q[0] < q[1]) == (a1 < a2) or a1 == a2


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


@settings(max_examples=30, deadline=None)
@given(
    st.integers(2, 12), st.integers(2, 12), st.sampled_from(["fail-safe", "minimum", "range"]), st.booleans()
)
def test_sweep_kernel_matches_broadcast_evaluation(na, nd, rule, fail_safe):
    """The fused compiled loop gives the same feasible points, margins and violation counts as
    plain numpy broadcasting."""
    study = explorer.default_study()
    x0 = Range(0.0, 80e-6, 3) if rule == "range" else rule
    ds = dataclasses.replace(
        study.design_space, A_r0=Range(0.03e-6, 0.5e-6, na), d=Range(0.3e-3, 2e-3, nd), x0=x0
    )
    s = study.replace(
        design_space=ds, constraints=dataclasses.replace(study.constraints, fail_safe=fail_safe)
    )
    g = build_grid(s)
    A, D, K, B = np.meshgrid(
        g.A_r0, g.d, np.arange(g.x0.shape[0]), np.arange(len(g.bender_names)), indexing="ij"
    )
    X0 = g.x0[K, np.searchsorted(g.d, D), B]
    o = evaluate_arrays(s.stage(), A, D, g.L_max[B], g.F_b_max[B], g.k_rb[B], X0, fail_safe=fail_safe)
    res = sweep(s, points_per_chunk=7)  # tiny chunks: the chunking must not change anything
    for name in CONSTRAINTS:
        assert res.violation_counts[name] == int((o["violated_bits"] & BIT[name] > 0).sum()), name
    np.testing.assert_array_equal(res.feasible_index, np.flatnonzero(o["feasible"].reshape(-1)))
    np.testing.assert_allclose(res.stroke_margin, o["stroke_margin"].reshape(-1)[res.feasible_index])


def _brute_rank(f1, f2):
    n = len(f1)
    rank = np.zeros(n, dtype=int)
    left = set(range(n))
    layer = 0
    while left:
        layer += 1
        front = [
            i
            for i in left
            if not any(f1[j] <= f1[i] and f2[j] <= f2[i] and (f1[j] < f1[i] or f2[j] < f2[i]) for j in left)
        ]
        for i in front:
            rank[i] = layer
        left -= set(front)
    return rank


@given(st.lists(st.tuples(st.integers(0, 6), st.integers(0, 6)), min_size=1, max_size=40))
def test_pareto_rank_matches_brute_force(points):
    f1 = np.array([p[0] for p in points], dtype=float)
    f2 = np.array([p[1] for p in points], dtype=float)
    np.testing.assert_array_equal(pareto_rank(f1, f2), _brute_rank(f1, f2))


def test_ranking_is_deterministic_and_front_first():
    study = explorer.load_study("studies/paper.toml")
    r1 = explorer.run_study(study).ranked
    r2 = explorer.run_study(study).ranked
    assert r1.equals(r2)
    assert r1["pareto_rank"].is_monotonic_increasing
    assert r1["feasible"].all() and not r1.isna().any().any()
    front = r1[r1["pareto_rank"] == 1]
    # along the front, more pilot flow buys more stroke margin
    assert front["qvr_max_lpm"].is_monotonic_increasing
    assert front["stroke_margin_um"].is_monotonic_increasing
