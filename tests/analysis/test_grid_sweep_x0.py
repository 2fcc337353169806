"""x0 as a design variable: the sweep's x0 axis and its free x0 rule, against a brute force
written here from the constraints (31)-(34) and the rule's definition, point by point."""

import dataclasses
import math

import numpy as np
import pytest

import explorer
from explorer.analysis.robust.tolerances import study_tolerances, yield_arrays
from explorer.analysis.survey.grid_sweep import sweep
from explorer.analysis.survey.study_survey import run_study
from explorer.core.errors import StudyError
from explorer.inputs.study import Range, study_from_dict
from explorer.pipeline.robustness import reference_rows

SEAT_MARGIN = 0.3  # the rule's cap on the relative margins (X0_SEAT_MARGIN, its documented value)


def _small(x0="free", **kw):
    st = explorer.load_study("studies/paper.toml")
    ds = dataclasses.replace(
        st.design_space, A_r0=Range(0.05e-6, 0.4e-6, 15), d=Range(0.4e-3, 1.6e-3, 13), x0=x0, **kw
    )
    return st.replace(design_space=ds)


def _brute_force(study):
    """Per (A_r0, d, bender): the axis, every point's violations, the rule's x0 (None if none feasible)."""
    st = study.stage()
    op_ = st.operating_point
    dp = op_.supply_pressure - op_.tank_pressure
    n = study.design_space.x0_points
    t = np.linspace(0.0, 1.0, n)
    counts = dict.fromkeys(("operating_point", "stroke", "force", "meter", "fail_safe"), 0)
    chosen = {}
    _, _, _, h, operating = st.ar0_quantities(study.design_space.A_r0.values())
    for a, A in enumerate(study.design_space.A_r0.values()):
        for j, d in enumerate(study.design_space.d.values()):
            F0 = math.pi * d * d / 4 * dp  # eq (18)
            for b, B in enumerate(study.benders):
                x0_fs = 1.2 * F0 / B.k_rb  # eq (34), factor 1.2
                lo = x0_fs  # fail-safe on (the paper's study): the lower bound is eq (34)'s
                if not operating[a]:
                    counts["operating_point"] += n
                    counts["force"] += n * (F0 > B.F_b_max + B.k_rb * lo)
                    continue
                xm = h[a] / d
                span = max(B.L_max - xm - lo, 0.0)
                best, best_k, first_k = -math.inf, None, None
                for k in range(n):
                    x0 = lo + t[k] * span
                    stroke = xm + x0 > B.L_max * (1 + 1e-12)
                    force = F0 > B.F_b_max + B.k_rb * x0
                    meter = 4 * xm >= d
                    fs = x0 < x0_fs * (1 - 1e-12)
                    counts["stroke"] += stroke
                    counts["force"] += force
                    counts["meter"] += meter
                    counts["fail_safe"] += fs
                    if stroke or force or meter or fs:
                        continue
                    first_k = k if first_k is None else first_k
                    F_seat = F0 + B.F_b_max / st.drive_voltage * st.remnant_voltage  # eqs (18), (23)
                    score = min((B.L_max - xm - x0) / B.L_max, 1 - F_seat / (B.k_rb * x0), SEAT_MARGIN)
                    if score > best:
                        best, best_k = score, k
                if best_k is not None:
                    if best <= 0:  # no x0 holds both margins: the most stroke margin
                        best_k = first_k
                    chosen[(a, j, b)] = lo + t[best_k] * span
    return counts, chosen


def test_free_x0_sweep_matches_the_brute_force():
    study = _small(x0_points=9)
    res = sweep(study)
    counts, chosen = _brute_force(study)
    na, nd, nx, nb = res.grid.shape
    assert nx == 9 and res.n_points == na * nd * 9 * nb
    cells = na * nd * nb
    for c, v in counts.items():  # a point exactly at the stroke limit may round either way
        assert abs(res.violation_counts[c] - v) <= (cells if c == "stroke" else 0), c
    a, j, k, b = res.unravel(res.feasible_index)
    got = {(int(a_), int(j_), int(b_)): x for a_, j_, b_, x in zip(a, j, b, res.x0)}
    assert set(got) == set(chosen) and len(chosen) > 20
    for key, x in chosen.items():
        assert got[key] == pytest.approx(x, rel=1e-12, abs=1e-15), key
    # the chosen x0 is on the axis: its index k says where
    g = res.grid
    lo = g.x0[0, j, b]
    xm = g.h[a] / g.d[j]
    np.testing.assert_allclose(res.x0, lo + k / (nx - 1) * np.maximum(g.L_max[b] - xm - lo, 0), rtol=1e-12)
    # and the stroke margin kept is the chosen point's
    np.testing.assert_allclose(res.stroke_margin, g.L_max[b] - xm - res.x0, rtol=1e-9, atol=1e-15)


def test_some_chosen_x0_is_above_the_fail_safe_value_and_none_below():
    res = sweep(_small())
    a, j, k, b = res.unravel(res.feasible_index)
    x0_fs = res.grid.x0_failsafe[j, b]
    assert np.all(res.x0 >= x0_fs * (1 - 1e-12))
    assert np.mean(res.x0 > x0_fs * 1.01) > 0.5


def test_evaluate_gives_the_sweeps_x0():
    study = _small()
    sr = run_study(study)
    for r in sr.ranked.head(5).itertuples():
        row = explorer.evaluate(study, A_r0=f"{r.A_r0_mm2} mm^2", d=f"{r.d_mm} mm", bender=r.bender)
        assert row["x0_mm"] == pytest.approx(r.x0_mm, rel=1e-9)


@pytest.mark.parametrize("rule", ["fail-safe", "minimum"])
def test_a_pinned_rule_still_pins_x0(rule):
    study = _small(x0=rule)
    sr = run_study(study)
    r = sr.ranked
    assert len(r) and sweep(study).grid.shape[2] == 1
    if rule == "fail-safe":
        np.testing.assert_allclose(r["x0_mm"], r["x0_failsafe_mm"], rtol=1e-12)
    else:  # eq (32): max(0, (F_flow0 - F_b,max)/k_rb)
        F = np.array([study.catalog[n].F_b_max for n in r["bender"]])
        K = np.array([study.catalog[n].k_rb for n in r["bender"]])
        expect = np.maximum(0.0, (r["F_flow0_N"].to_numpy() - F) / K) * 1e3
        np.testing.assert_allclose(r["x0_mm"], expect, rtol=1e-9, atol=1e-15)


def test_reference_design_keeps_its_own_x0():
    """The paper's design (its Table 3: x0 = 0.05793 mm, the fail-safe value) in a free study."""
    study = explorer.load_study("studies/paper.toml")
    assert study.design_space.x0 == "free"
    refs = reference_rows(study)
    assert refs["x0_mm"].iloc[0] == pytest.approx(0.05793, abs=5e-6)


def test_free_x0_raises_the_yield():
    """At the x0 the rule picks, the yield is above that at the lower bound (eq 34) for most designs."""
    study = _small()
    sr = run_study(study)
    top = sr.ranked.head(60)
    tol = dataclasses.replace(study_tolerances(study), samples=256)
    stage = study.stage()
    benders = list(study.benders)
    bi = np.array([[b.name for b in benders].index(n) for n in top["bender"]])
    A, d = top["A_r0_mm2"].to_numpy() * 1e-6, top["d_mm"].to_numpy() * 1e-3
    y_free = yield_arrays(stage, benders, A, d, bi, top["x0_mm"].to_numpy() * 1e-3, tol, fail_safe=True)[
        "yield"
    ]
    y_fs = yield_arrays(
        stage, benders, A, d, bi, top["x0_failsafe_mm"].to_numpy() * 1e-3, tol, fail_safe=True
    )["yield"]
    assert np.mean(y_free > y_fs) > 0.5
    assert y_free.max() > y_fs.max() + 0.1


def test_study_defaults_and_errors():
    ds = explorer.load_study("studies/paper.toml").design_space
    assert ds.x0_free and ds.n_x0 == 32
    st = _small()
    assert st.fail_safe  # a free x0's lower bound is eq (34)'s unless the study says otherwise
    base = {"study": {"name": "t"}}
    with pytest.raises(StudyError, match="x0_points"):
        study_from_dict({**base, "design_space": {"x0": "fail-safe", "x0_points": 8}})
    with pytest.raises(StudyError, match="x0_points"):
        study_from_dict({**base, "design_space": {"x0_points": 1}})
    s = study_from_dict({**base, "design_space": {"x0_points": 8}})
    assert s.design_space.n_x0 == 8
