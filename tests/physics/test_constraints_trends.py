"""Each published trend of the paper's Figures 4–8 (as docs/model.md lists them), one test each."""

import numpy as np
import pytest

import explorer
from explorer.physics.constraints import Stage

STAGE = Stage()
A = np.linspace(0.05e-6, 0.40e-6, 7001)


def h_of(A_r0):
    return STAGE.ar0_quantities(A_r0)[3]


def test_x_max_flat_minimum_near_0p175():
    """Fig. 4: for a given d, x_max has a flat minimum; the equations put it near 0.175 mm² and
    within 1 % of it from 0.147 to 0.212 mm² (the paper reads 0.15 off its figure)."""
    h = h_of(A)
    i = np.argmin(h)
    assert 0.170e-6 <= A[i] <= 0.180e-6
    within = A[h <= 1.01 * h[i]]
    assert within[0] == pytest.approx(0.147e-6, abs=0.002e-6)
    assert within[-1] == pytest.approx(0.212e-6, abs=0.002e-6)


def test_x_max_inverse_in_d():
    """Fig. 4: x_max ∝ 1/d."""
    d = np.array([0.5e-3, 1e-3, 1.5e-3])
    o = explorer.physics.constraints.evaluate_arrays(STAGE, 0.1e-6, d, 115e-6, 39, 340e3, 0.0)
    np.testing.assert_allclose(o["x_max"] * d, o["x_max"][1] * d[1], rtol=1e-12)


def test_qvr_grows_with_A_r0():
    """Fig. 7: (q_v,r)_max grows with A_r0."""
    p_l, p_r, q, h, ok = STAGE.ar0_quantities(A)
    assert np.all(np.diff(q[ok]) > 0)


def test_pilot_pressures_drop_steeply_and_vanish_near_0p063():
    """Fig. 8: p_l and p_r drop steeply below about 0.15 mm² and reach zero near 0.062–0.064 mm²."""
    p_l, p_r, q, h, ok = STAGE.ar0_quantities(A)
    slope = np.gradient(p_r, A)
    # steeper below 0.15 mm² than above: the slope at 0.08 is many times that at 0.25
    s = lambda a: np.interp(a, A, slope)  # noqa: E731
    assert s(0.08e-6) > 5 * s(0.25e-6)
    # p_r reaches the tank pressure, p_l (gauge) zero, between 0.062 and 0.064 mm²
    a_star = STAGE.A_r0_min
    assert 0.062e-6 <= a_star <= 0.064e-6
    a_pl0 = A[np.argmin(np.abs(p_l - 1e5))]
    assert 0.062e-6 <= a_pl0 <= 0.064e-6
    assert not ok[A < a_star].any() and ok[A > a_star].all()


def test_cmbr03_has_too_little_stroke_everywhere():
    """Fig. 5: CMBR03 has too little stroke for every d and A_r0 (fail-safe x0)."""
    import dataclasses

    from explorer.analysis.survey.grid_sweep import sweep

    study = explorer.load_study("studies/paper.toml")

    ds = dataclasses.replace(
        study.design_space,
        benders=("CMBR03",),
        A_r0=explorer.inputs.study.Range(0.064e-6, 0.4e-6, 200),
        d=explorer.inputs.study.Range(0.2e-3, 3e-3, 300),
    )
    s = study.replace(design_space=ds)
    res = sweep(s)
    assert res.n_feasible == 0
    assert res.violation_counts["stroke"] == res.n_points


def test_flow_force_exceeds_every_blocking_force_above_1p54mm():
    """Fig. 6: for d above about 1.54 mm the flow force at x = 0 exceeds every catalog bender's
    blocking force (the paper says 1.5)."""
    cat = explorer.load_catalog()
    F_max = max(b.F_b_max for b in cat)
    d = np.linspace(1.0e-3, 2.0e-3, 10001)
    F0 = STAGE.F_flow0(d)
    d_cross = d[np.argmax(F0 > F_max)]
    assert d_cross == pytest.approx(1.54e-3, abs=0.005e-3)


def test_meter_ratio_near_its_limit_at_half_a_millimetre():
    """Fig. 5: at d = 0.5 mm the nozzle-to-gap area ratio is about 1.15, near the limit of (33)."""
    o = explorer.physics.constraints.evaluate_arrays(STAGE, 0.1e-6, 0.5e-3, 115e-6, 39, 340e3, 0.0)
    assert float(o["meter_ratio"]) == pytest.approx(1.15, abs=0.01)
