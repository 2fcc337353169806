"""Robust ranking, distinct candidates and the recommendation (issue 12), on the paper's study
and on the 8 mm / 280 bar study."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

import explorer
from explorer.analysis.robust.selection import design_distance, select_distinct
from explorer.analysis.robust.tolerances import study_tolerances, yield_arrays
from explorer.analysis.survey.study_survey import run_study
from explorer.core.errors import EXIT_YIELD_NOT_MET
from explorer.inputs.study.tolerances import PARAMETERS
from explorer.pipeline.robust_stage import robust_stage

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "studies" / "paper.toml"
LARGE = ROOT / "studies" / "large_spool.toml"


@pytest.fixture(scope="module")
def paper():
    study = explorer.load_study(PAPER)
    sr = run_study(study)
    rs = robust_stage(study, sr)
    rs.recommend(None)
    return study, sr, rs


def test_confirmed_candidates_are_pairwise_distinct(paper):
    study, sr, rs = paper
    c = rs.task_rows
    assert len(c) == study.ranking.top_k
    spans = rs.result.spans
    for i in range(len(c)):
        for j in range(i + 1, len(c)):
            assert design_distance(c, i, j, spans) >= study.ranking.min_separation
    # across benders: every bender that has an eligible design is among the candidates
    assert set(c["bender"]) == set(rs.result.ranking.table["bender"])


def test_neighbouring_grid_points_are_not_distinct():
    t = pd.DataFrame(
        {
            "bender": ["CMBR08"] * 3 + ["CMBR07"],
            "A_r0_mm2": [0.1, 0.1025, 0.3, 0.1],
            "d_mm": [0.8, 0.8, 1.2, 0.8],
            "x0_mm": [0.03, 0.03, 0.07, 0.08],
            "robust_rank": [1, 1, 1, 1],
            "qvr_max_lpm": [1.18, 1.181, 1.3, 1.2],
            "stroke_margin_p05_um": [1.0, 1.1, 9.0, 3.0],
        }
    )
    spans = [0.35, 1.2, 0.1]
    assert design_distance(t, 0, 1, spans) < 0.05 < design_distance(t, 0, 2, spans)
    assert design_distance(t, 0, 3, spans) >= 1.0  # another bender
    chosen = select_distinct(t, 4, 0.05, spans=spans)
    assert not {0, 1} <= set(chosen) and 3 in chosen


def test_recommendation_meets_the_yield_or_says_why_not(paper):
    study, sr, rs = paper
    rec = rs.recommendation
    best = rec["design"]
    if rec["meets_min_yield"]:
        assert best["yield"] >= study.ranking.yield_target and best["stroke_margin_p05_um"] > 0
    else:
        # no design does: it says so, names the tolerance and recommends the highest yield
        assert "No design of this study meets the yield" in rec["text"]
        worst = rec["worst_tolerance"]["parameter"]
        assert worst in PARAMETERS and PARAMETERS[worst][1] in rec["text"]
        assert best["yield"] == pytest.approx(rs.task_rows["yield"].max())
        assert best["yield"] <= sr.ranked["yield"].max()
        assert rec["binding_constraint"]["constraint"] in rec["text"] or "fails most often" in rec["text"]


def test_the_papers_design_is_a_reference_with_its_own_yield(paper):
    study, sr, rs = paper
    refs = rs.recommendation["reference_designs"]
    assert [r["name"] for r in refs] == ["paper"]
    r = refs[0]
    assert r["bender"] == "CMBR08" and r["A_r0_mm2"] == pytest.approx(0.1) and r["d_mm"] == pytest.approx(1.0)
    assert r["x0_mm"] == pytest.approx(0.05793, abs=5e-6)  # Table 3's fail-safe x0
    tol = study_tolerances(study)
    b = list(study.catalog)
    i = [x.name for x in b].index("CMBR08")
    own = yield_arrays(study.stage(), b, [1e-7], [1e-3], [i], [r["x0_mm"] * 1e-3], tol, fail_safe=True)
    assert r["yield"] == pytest.approx(float(own["yield"][0]))
    assert "Reference design paper" in rs.recommendation["text"]


def test_large_spool_says_no_design_meets_the_yield_with_its_own_exit_status(tmp_path):
    out = tmp_path / "o"
    r = subprocess.run(
        [sys.executable, "-m", "explorer.cli", "run", str(LARGE), "--out", str(out), "--no-confirm"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=600,
    )
    rec = json.loads((out / "recommendation.json").read_text())
    if rec["meets_min_yield"]:
        assert r.returncode == 0 and rec["design"]["yield"] >= 0.99
    else:
        assert r.returncode == EXIT_YIELD_NOT_MET != 2, r.stderr[-2000:]
        assert "warning: No design of this study meets the yield of 99.0%" in r.stdout
        assert rec["worst_tolerance"]["parameter"] in PARAMETERS and rec["binding_constraint"]["constraint"]
    assert "Traceback" not in r.stderr
    html = (out / "report.html").read_text()
    assert html.index("Recommendation") < html.index("Summary")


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


def test_robust_objective_backs_the_constraints_off_by_their_spread():
    from explorer.analysis.optimise.backoff import BACKOFF_TOL, optimise_robust
    from explorer.inputs.study import study_from_dict

    d = _paper_dict()
    d["optimise"]["requirements"] = {"qvr_max": "1.3 L/min", "benders": ["CMBR08"]}
    d["tolerances"] = {"L_max": {"rel_sd": 0.05}, "F_b_max": {"rel_sd": 0.05}, "k_rb": {"rel_sd": 0.05}}
    r = optimise_robust(study_from_dict(d, str(PAPER), PAPER.parent), "min_qvr")
    assert r.feasible, r.message
    o = r.optimum
    # the least pilot flow at which the margins survive the tolerances: its 5th percentiles hold
    assert o["stroke_margin_p05_um"] >= -BACKOFF_TOL * 1e6 and o["force_margin_p05_N"] >= -0.1
    assert o["backoff_stroke_um"] > 0 and o["qvr_max_lpm"] <= 1.3
    # with the default 10 % bender spreads and the paper's 1.2 L/min no bender keeps its margin
    d = _paper_dict()
    d["optimise"]["requirements"]["benders"] = ["CMBR08"]
    strict = optimise_robust(study_from_dict(d, str(PAPER), PAPER.parent))
    assert not strict.feasible and "misses stroke_margin" in strict.message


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
