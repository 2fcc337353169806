"""The optimiser and the null leakage after motion (review): the floating-valve null state of the
simplified model (explorer/physics/constraints.py evaluate_arrays x_null, q_null with the hysteresis
remnant force) is reported for the optimum and the front, and ``[optimise.requirements]
seated_at_null`` constrains the inner problem to designs that stay shut at null."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from explorer.analysis.optimise import OBJECTIVES, optimise
from explorer.core.units import DISPLAY_FACTOR
from explorer.physics.constraints import evaluate_arrays

MM, UM, MM2, LPM = (DISPLAY_FACTOR[k] for k in ("mm", "um", "mm2", "lpm"))
SEATED = {"qvr_max": "1.2 L/min", "seated_at_null": True}


@pytest.fixture(scope="module")
def seated(study):
    return optimise(study, requirements=SEATED, points=8)


def _null(study, o):
    b = study.catalog[o["bender"]]
    return evaluate_arrays(
        study.stage(),
        o["A_r0_mm2"] / MM2,
        o["d_mm"] / MM,
        b.L_max,
        b.F_b_max,
        b.k_rb,
        o["x0_mm"] / MM,
        fail_safe=True,
    )


def test_default_optimum_floats_and_says_so(study):
    """The paper study's optimum (seated_at_null off, the default) floats open at null: optimum.json
    and pareto.csv carry x_null_um and q_null_lpm, and a warning names it against the study's
    q_null_lpm <= 0.05 requirement."""
    res = optimise(study, points=8)
    o = res.optimum
    assert o["seated_at_null"] is False
    assert o["x_null_um"] > 1.0 and o["q_null_lpm"] > 0.05
    e = _null(study, o)
    assert o["x_null_um"] == pytest.approx(float(e["x_null"]) * UM, rel=1e-9)
    assert o["q_null_lpm"] == pytest.approx(float(e["q_null"]) * LPM, rel=1e-9)
    w = [x for x in o["warnings"] if "floats" in x]
    assert len(w) == 1 and "q_null_lpm <= 0.05" in w[0] and "seated_at_null = true" in w[0], o["warnings"]
    assert o["warnings"] == res.warnings
    p = res.pareto
    assert {"x_null_um", "q_null_lpm"} <= set(p.columns)
    rows = p[p["d_mm"].notna()]
    cat = {b.name: b for b in study.catalog}
    for r in rows.itertuples():
        b = cat[r.bender]
        e = evaluate_arrays(
            study.stage(), r.A_r0_mm2 / MM2, r.d_mm / MM, b.L_max, b.F_b_max, b.k_rb, r.x0_mm / MM
        )
        assert r.x_null_um == pytest.approx(float(e["x_null"]) * UM, rel=1e-9, abs=1e-12)
        assert r.q_null_lpm == pytest.approx(float(e["q_null"]) * LPM, rel=1e-9)
    assert (rows["x_null_um"] > 0).any()  # the default front floats somewhere


@pytest.mark.slow
def test_seated_optimum_is_seated_on_the_exact_bound(study, seated):
    o = seated.optimum
    assert seated.feasible and o["seated_at_null"] is True and "seated" in o["active"].split(";")
    e = _null(study, o)
    assert float(e["x_null"]) == 0.0 and o["x_null_um"] == 0.0
    assert o["q_null_lpm"] < 0.05 and not [w for w in o["warnings"] if "null" in w]
    # on the exact bound (eqs 11, 14, 16 with the roughness area, not the conservative p_null = p_P
    # of the conic problem): 1e-9 less pre-compression and the valve floats
    b = study.catalog[o["bender"]]
    less = evaluate_arrays(
        study.stage(),
        o["A_r0_mm2"] / MM2,
        o["d_mm"] / MM,
        b.L_max,
        b.F_b_max,
        b.k_rb,
        o["x0_mm"] / MM * (1 - 1e-9),
    )
    assert float(less["x_null"]) > 0.0
    # every solved front row meets it too
    rows = seated.pareto[seated.pareto["d_mm"].notna()]
    assert len(rows) > 10 and (rows["x_null_um"] == 0.0).all()


def _seated_sweep(study, benders, A, d, x0_of, q_max):
    """Best stroke margin [µm] of the grid A × d × x0 (x0_of(bender) -> array) among the designs the
    design core calls feasible (eq 34 on, as the study's x0 rule) and seated at null (x_null == 0),
    with qvr_max <= q_max: (value, bender, A, d, x0)."""
    st = study.stage()
    best = (-math.inf, None, None, None, None)
    for name in benders:
        b = study.catalog[name]
        X = np.asarray(x0_of(b), dtype=float)
        for a in A:
            o = evaluate_arrays(st, a, d[:, None], b.L_max, b.F_b_max, b.k_rb, X[None, :], fail_safe=True)
            ok = o["feasible"] & (o["x_null"] == 0.0) & (o["qvr_max"] <= q_max)
            if not ok.any():
                continue
            sm = np.where(ok, o["stroke_margin"], -np.inf)
            i, j = np.unravel_index(np.argmax(sm), sm.shape)
            if sm[i, j] * UM > best[0]:
                best = (float(sm[i, j]) * UM, name, float(a), float(d[i]), float(X[j]))
    return best


@pytest.mark.slow
def test_seated_optimum_never_worse_than_dense_sweep_of_seated_designs(study, seated):
    """Against a dense 3-D sweep (A_r0, d, x0) of the designs the design core calls seated at null:
    globally over every bender (36 × 121 × 401 points each: 0.85 µm below the optimum), then a
    fine box around the optimum (the sharp check: steps of 0.05 µm in d and 0.5 nm in x0, while
    the conic problem's conservative p_null = p_P alone would leave 16 nm of x0 on the table)."""
    o = seated.optimum
    q = 1.2 / LPM
    ds = study.design_space
    A = np.linspace(ds.A_r0.min, ds.A_r0.max, 36)
    d = np.linspace(ds.d.min, ds.d.max, 121)
    glob = _seated_sweep(study, study.catalog.names, A, d, lambda b: np.linspace(0, b.L_max, 401), q)
    assert glob[0] <= o["stroke_margin_um"] + 1e-6, (glob, o["stroke_margin_um"])
    assert glob[1] == o["bender"] and o["stroke_margin_um"] - glob[0] < 1.0
    A0, d0, x00 = o["A_r0_mm2"] / MM2, o["d_mm"] / MM, o["x0_mm"] / MM
    Ab = np.linspace(A0 * 0.98, A0, 41)  # qvr_max <= 1.2 L/min binds: A_r0 <= A0
    db = np.linspace(d0 - 5e-6, d0 + 5e-6, 201)
    box = _seated_sweep(study, [o["bender"]], Ab, db, lambda b: np.linspace(x00 - 1e-7, x00 + 1e-7, 401), q)
    assert box[0] <= o["stroke_margin_um"] + 1e-6, (box, o["stroke_margin_um"])
    assert o["stroke_margin_um"] - box[0] < 1e-3, (box, o["stroke_margin_um"])


@pytest.mark.slow
@pytest.mark.parametrize("objective", list(OBJECTIVES))
def test_every_objective_seated_and_feasible(study, objective):
    res = optimise(study, objective=objective, requirements=SEATED, points=6)
    assert res.feasible, objective
    o = res.optimum
    e = _null(study, o)
    assert bool(e["feasible"]) and float(e["x_null"]) == 0.0, objective


@pytest.mark.slow
def test_paper_optimum_moves(study, seated):
    """Where the optimum goes (the note's numbers, locked loosely): CMBR07 at d = 0.45 mm floats;
    seated it is CMBR08 at a larger nozzle, A_r0 still on the qvr_max bound."""
    off = optimise(study, points=4).optimum
    o = seated.optimum
    assert off["bender"] == "CMBR07" and off["d_mm"] == pytest.approx(0.4506, abs=1e-3)
    assert off["stroke_margin_um"] == pytest.approx(15.218, abs=1e-2)
    assert o["bender"] == "CMBR08" and o["d_mm"] == pytest.approx(0.807, abs=2e-3)
    assert o["A_r0_mm2"] == pytest.approx(off["A_r0_mm2"], rel=1e-6)
    assert o["stroke_margin_um"] == pytest.approx(11.516, abs=1e-2)


def test_seated_infeasible_request_is_diagnosed(study):
    """CMBR07 with 20 µm of stroke margin: met floating (22.98 µm at best), not seated (17.71 µm):
    the elastic problem names the stroke margin and the shortfall."""
    req = {"benders": ["CMBR07"], "stroke_margin": "20 um"}
    assert optimise(study, requirements=dict(req, seated_at_null=False), points=4).feasible
    res = optimise(study, requirements=dict(req, seated_at_null=True), points=4)
    assert not res.feasible
    v = res.optimum["violations"]
    assert v[0]["constraint"] == "stroke" and v[0]["short_by"] == pytest.approx(20 - 17.707, abs=1e-2)
    json.dumps(res.to_json_dict(), allow_nan=False)
