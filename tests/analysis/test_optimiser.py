"""The optimiser (explorer.analysis.optimise.optimiser, issue 4): exact optimum against dense
sweeps, feasibility by the design core, solver status, infeasible requests, the [optimise] section,
listed sizes and the sweep's x0 rule."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from helpers.paths import PAPER

from explorer.analysis.optimise import OBJECTIVES, PARETO_COLUMNS, optimise
from explorer.analysis.survey.grid_sweep import build_grid, sweep
from explorer.analysis.survey.study_survey import run_study
from explorer.api import evaluate
from explorer.core.units import DISPLAY_FACTOR
from explorer.inputs.study import load_study, study_from_dict

MM, UM, MM2, LPM = (DISPLAY_FACTOR[k] for k in ("mm", "um", "mm2", "lpm"))


@pytest.fixture(scope="module")
def study():
    """The paper's main stage and design space, without the paper study's own [optimise]
    requirements (the tests state theirs)."""
    s = load_study(PAPER)
    return s.replace(sections={k: v for k, v in s.sections.items() if k != "optimise"})


@pytest.fixture(scope="module")
def default_result(study):
    return optimise(study, points=25)


def _sweep_best(study, n, qvr_max=None):
    """Best stroke margin [µm] of a dense, nested A_r0 × d grid sweep of the study's space."""
    ds = study.design_space
    A = np.linspace(ds.A_r0.min, ds.A_r0.max, n)
    d = np.linspace(ds.d.min, ds.d.max, n)
    g = build_grid(study, A_r0=A, d=d)
    sw = sweep(study, grid=g)
    sm = sw.stroke_margin
    if qvr_max is not None:
        a = sw.unravel(sw.feasible_index)[0]
        sm = np.where(g.qvr_max[a] <= qvr_max, sm, -np.inf)
    return float(sm.max()) * UM


@pytest.mark.slow
@pytest.mark.parametrize("rule", ["fail-safe", "minimum"])
def test_optimum_never_worse_than_dense_sweep_and_sweep_converges(study, rule):
    st = study.replace(design_space=dataclasses.replace(study.design_space, x0=rule))
    res = optimise(st, points=5)
    assert res.feasible
    opt = res.optimum["stroke_margin_um"]
    # nested grids (n - 1 = 25·4^k): each refinement contains the coarser grid, so the sweep's
    # best can only rise; it must never exceed the optimum (tolerance: the optimiser's tie
    # tolerance of 1e-6 µm plus rounding)
    gaps = []
    for n in (26, 101, 401, 1601):
        best = _sweep_best(st, n)
        assert best <= opt + 2e-6, (n, best, opt)
        gaps.append(opt - best)
    assert all(g2 <= g1 + 1e-9 for g1, g2 in zip(gaps, gaps[1:])), gaps
    assert gaps[0] > 1e-3  # the coarse grid really is coarse: the test can fail
    # finest grid step 0.00075 mm in d. Fail-safe: smooth optimum at d* ~ 0.44 mm, curvature of
    # x_max + x0 ~ 1.6e3 µm/mm², gap <= 0.5·1.6e3·0.00075² ≈ 5e-4 µm. Minimum rule: the optimum
    # is the kink where (32) starts to need x0 (d² = F_b,max/c), slopes -56 and +417 µm/mm on
    # either side, so the gap is first order: <= 56·0.00075 ≈ 0.04 µm
    assert gaps[-1] < (1e-3 if rule == "fail-safe" else 0.05), gaps


@pytest.mark.slow
def test_paper_optimum_locked_and_closed_form(study, default_result):
    o = default_result.optimum
    # locked values (the code's own, 1e-6 relative) so that an unintended change shows
    assert o["bender"] == "CMBR07"
    assert o["stroke_margin_um"] == pytest.approx(22.98023, rel=1e-6)
    assert o["A_r0_mm2"] == pytest.approx(0.17523, rel=1e-3)  # flat minimum of x_max: loose
    assert o["active"] == "fail_safe"
    # closed form: with x0 on the fail-safe bound a·d², stroke margin L − h/d − a·d² is largest at
    # d = (h/(2a))^(1/3) (unless (33) or the d bounds cut it). The value is flat there, so the
    # solver's ~1e-8 relative optimality gap leaves d uncertain to ~sqrt(1e-8) = 1e-4 relative,
    # while the margin itself agrees to 1e-6 µm (second order in the error of d)
    st = study.stage()
    b = study.catalog["CMBR07"]
    h = float(st.ar0_quantities(o["A_r0_mm2"] / MM2)[3])
    a = float(st.x0_failsafe(1.0, b.k_rb))
    d_star = max((h / (2 * a)) ** (1 / 3), 2 * math.sqrt(h))
    assert o["d_mm"] / MM == pytest.approx(d_star, rel=1e-4)
    sm_star = (b.L_max - h / d_star - a * d_star**2) * UM
    assert o["stroke_margin_um"] == pytest.approx(sm_star, abs=1e-6)


@pytest.mark.slow
def test_every_returned_design_passes_the_design_core(study):
    for obj in OBJECTIVES:
        res = optimise(study, objective=obj, points=12)
        assert res.feasible, obj
        assert res.optimum["feasible"] is True, obj
        rows = res.pareto[
            res.pareto["status"].isin(["optimal", "optimal_inaccurate"]) & res.pareto["d_mm"].notna()
        ]
        assert len(rows) > 10, obj
        for r in rows.itertuples():
            rec = evaluate(study, A_r0=r.A_r0_mm2 / MM2, d=r.d_mm / MM, bender=r.bender, x0=r.x0_mm / MM)
            assert rec["feasible"], (obj, r.bender, r.A_r0_mm2, rec["violated"])


@pytest.mark.slow
def test_pareto_columns_and_front(default_result):
    p = default_result.pareto
    for c in (
        "bender",
        "A_r0_mm2",
        "qvr_max_lpm",
        "d_mm",
        "x0_mm",
        "x_max_mm",
        "stroke_margin_um",
        "force_margin_N",
        "active",
        "status",
    ):
        assert c in p.columns
    assert list(p.columns) == PARETO_COLUMNS
    assert len(p) == 25 * 6
    # below A_r0 ~ 0.0625 mm² there is no operating point: infeasible rows, not NaN designs
    low = p[p["A_r0_mm2"] < 0.06]
    assert (low["status"] == "no_operating_point").all() and len(low)
    front = p[p["on_front"]]
    assert set(front["bender"]) == {"CMBR07", "CMBR08"}
    for _, f in front.groupby("bender"):
        f = f.sort_values("qvr_max_lpm")
        assert np.all(np.diff(f["stroke_margin_um"]) > 0)  # more pilot flow buys more margin
    # CMBR03 has too little stroke for every design (the paper's finding)
    assert (p[p["bender"] == "CMBR03"]["status"] != "optimal").all()


def test_qvr_requirement_bisection_exact(study):
    q = 1.2 / LPM
    res = optimise(study, requirements={"qvr_max": "1.2 L/min"}, points=5)
    o = res.optimum
    assert res.feasible
    # at the bound up to the tie-break: 1e-6 µm of margin at ~500 µm per L/min is 2e-9 L/min
    assert o["qvr_max_lpm"] <= 1.2 and o["qvr_max_lpm"] == pytest.approx(1.2, rel=1e-8)
    assert "qvr_max requirement binds" in o["why_not_better"]
    for n in (101, 401):
        assert _sweep_best(study, n, qvr_max=q) <= o["stroke_margin_um"] + 2e-6
    assert o["sensitivities"]["per_lpm_qvr_max"] > 0


@pytest.mark.slow
def test_duals_are_sensitivities(study):
    # force-margin objective: (31) binds, x0 = L_max − s − h/d, so one more µm of free stroke buys
    # exactly k_rb·1 µm of force margin: the dual, the finite difference and the physics agree
    res = optimise(study, objective="force_margin", points=5)
    o = res.optimum
    k = study.catalog[o["bender"]].k_rb / UM  # N/µm
    assert "stroke" in o["active"].split(";")
    assert o["duals"]["stroke"] == pytest.approx(k, rel=1e-6)  # solver tolerance
    assert o["sensitivities"]["per_um_L_max"] == pytest.approx(k, rel=1e-6)
    # stroke objective along the rising branch of the front: d(margin)/d(qvr) from the duals
    # (envelope theorem) against a difference of neighbouring optimal values
    p = optimise(study, points=200).pareto
    f = p[(p["bender"] == "CMBR08") & p["on_front"]].sort_values("A_r0_mm2")
    i = len(f) // 3
    fd = np.gradient(f["stroke_margin_um"].to_numpy(), f["qvr_max_lpm"].to_numpy())[i]
    assert f["sens_qvr_max"].to_numpy()[i] == pytest.approx(fd, rel=2e-2)  # 2nd-order FD on a 200-grid


def test_solver_status_surfaced_not_swallowed(study):
    res = optimise(study, points=4, solver_options={"max_iter": 1})
    statuses = set(res.pareto["status"])
    assert statuses - {"optimal", "no_operating_point", "infeasible"}, statuses
    assert res.warnings and any("other than optimal" in w for w in res.warnings)
    assert res.optimum["warnings"] == res.warnings
    # the options do not leak into the next call (cvxpy keeps the solver between solves)
    again = optimise(study, points=4)
    assert again.feasible and not [w for w in again.warnings if "solver" in w]


@pytest.mark.parametrize(
    "req, needle, short",
    [
        ({"stroke_margin": "50 um"}, "stroke_margin >= 50 µm (31)", 50 - 22.98023),
        ({"qvr_max": "1.0 L/min"}, "qvr_max <= 1 L/min cannot be met", None),
        ({"benders": ["CMBR03"]}, "stroke (31)", None),
    ],
)
def test_infeasible_request_names_the_constraint(study, req, needle, short):
    res = optimise(study, requirements=req, points=4)
    assert not res.feasible
    o = res.optimum
    assert o["feasible"] is False and needle in o["message"], o["message"]
    assert o["violations"] and o["violations"][0]["short_by"] > 0
    if short is not None:
        assert o["violations"][0]["short_by"] == pytest.approx(short, abs=1e-4)  # two solves' tolerance
    json.dumps(res.to_json_dict(), allow_nan=False)


def test_study_section_drives_optimise():
    st = study_from_dict(
        {
            "optimise": {
                "objective": "min_d",
                "points": 4,
                "requirements": {"d_min": "0.6 mm", "benders": ["CMBR08"]},
            }
        },
        "x.toml",
    )
    res = optimise(st)
    assert res.objective == "min_d" and len(res.pareto) == 4
    assert res.optimum["bender"] == "CMBR08" and res.optimum["d_mm"] >= 0.6 - 1e-12


def test_infeasible_front_rows_say_why(study):
    """A front point with no design names the constraint and the shortfall, not just "not solved":
    CMBR03 lacks stroke everywhere (docs/model.md), by more than the 44.7 µm it misses at its best A_r0."""
    res = optimise(study, points=12)
    p = res.pareto
    rows = p[(p["bender"] == "CMBR03") & (p["status"] != "no_operating_point")]
    assert len(rows) and rows["violated"].str.startswith("stroke (31): short by").all()
    short = rows["violated"].str.extract(r"short by ([0-9.]+)")[0].astype(float)
    assert (short > 40).all()
    assert (p.loc[p["status"] == "no_operating_point", "violated"] == "operating_point").all()


def _paper_dict():
    import tomllib

    d = tomllib.loads(PAPER.read_text())
    d.pop("reference_designs", None)
    d["optimise"]["points"] = 2  # the front is not under test here: the optimum is exact
    return d


def test_optimiser_returns_one_of_the_listed_orifices():
    from explorer.analysis.optimise import optimise
    from explorer.inputs.study import study_from_dict

    d = _paper_dict()
    sizes = [0.08, 0.1, 0.12, 0.15, 0.2]  # mm², orifices one can buy
    d["design_space"]["A_r0"] = [f"{a} mm^2" for a in sizes]
    o = optimise(study_from_dict(d, str(PAPER), PAPER.parent))
    assert o.feasible
    A = o.optimum["A_r0_mm2"]
    assert min(abs(A - a) for a in sizes) <= 1e-12 * A, A
    assert o.optimum["qvr_max_lpm"] <= 1.2  # the study's [optimise.requirements]


def test_optimiser_keeps_the_sweeps_x0_rule_when_fail_safe_is_off():
    """With x0 = "fail-safe" the sweep sets x0 to eq (34)'s value whatever [constraints] says; the
    optimiser's x0 is bounded by that value too, not free down to 0."""
    from explorer.analysis.optimise import optimise
    from explorer.inputs.study import study_from_dict

    d = _paper_dict()
    d["design_space"]["x0"] = "fail-safe"  # the rule pinned (the shipped study's x0 is free)
    d["constraints"] = {"fail_safe": False}
    st = study_from_dict(d, str(PAPER), PAPER.parent)
    o = optimise(st)
    b = st.catalog[o.optimum["bender"]]
    x0_fs = float(st.stage().x0_failsafe(o.optimum["d_mm"] * 1e-3, b.k_rb)) * 1e3
    assert o.optimum["x0_mm"] >= x0_fs * (1 - 1e-9)


def test_optimiser_with_listed_bores_and_orifices_matches_the_sweep_of_the_same_lists():
    """Lists of A_r0 and d are discrete sizes: the optimiser's answer is the best point of the
    sweep over exactly those sizes (same x0 rule, same constraints, qvr_max <= 1.2 L/min)."""
    from explorer.analysis.optimise import optimise
    from explorer.inputs.study import study_from_dict

    d = _paper_dict()
    d["design_space"]["x0"] = (
        "fail-safe"  # one x0 rule for both (a free x0's sweep trades stroke for the seat)
    )
    d["design_space"]["A_r0"] = ["0.08 mm^2", "0.1 mm^2", "0.12 mm^2", "0.15 mm^2"]
    d["design_space"]["d"] = ["0.5 mm", "0.6 mm", "0.7 mm", "0.8 mm", "1.0 mm", "1.2 mm"]
    st = study_from_dict(d, str(PAPER), PAPER.parent)
    o = optimise(st).optimum
    ranked = run_study(st).ranked
    ok = ranked[ranked["qvr_max_lpm"] <= 1.2]
    best = ok.loc[ok["stroke_margin_um"].idxmax()]
    assert o["d_mm"] in (0.5, 0.6, 0.7, 0.8, 1.0, 1.2) and o["bender"] == best["bender"]
    assert o["A_r0_mm2"] == pytest.approx(best["A_r0_mm2"]) and o["d_mm"] == pytest.approx(best["d_mm"])
    assert o["stroke_margin_um"] == pytest.approx(best["stroke_margin_um"], abs=1e-6)
