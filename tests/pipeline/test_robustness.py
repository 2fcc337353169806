"""The robust part of a run (explorer.pipeline.robustness; issue 12) on the paper's study:
distinct candidates, the recommendation, the paper's design as a reference with its own yield."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from helpers.design_core import design_core_samples
from helpers.paths import PAPER

import explorer
from explorer.analysis.robust.selection import design_distance
from explorer.analysis.robust.tolerances import draw_samples, study_tolerances
from explorer.analysis.survey.study_survey import run_study
from explorer.inputs.study.tolerances import PARAMETERS
from explorer.pipeline.robustness import robust_stage


@pytest.fixture(scope="module")
def paper():
    study = explorer.load_study(PAPER)
    sr = run_study(study)
    rs = robust_stage(study, sr)
    rs.recommend(None)
    return study, sr, rs


@pytest.mark.slow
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


@pytest.mark.slow
def test_recommendation_meets_the_yield_or_says_why_not(paper):
    """The paper's study under the default tolerances: no design meets the 99 % yield (the best
    keeps about 43 %: the null leakage and the bender's stroke spread); the recommendation says
    so, names the tolerance and recommends the highest yield."""
    study, sr, rs = paper
    rec = rs.recommendation
    best = rec["design"]
    assert rec["meets_min_yield"] is False and best["yield"] < study.ranking.yield_target
    # no design does: it says so, names the tolerance and recommends the highest yield
    assert "No design of this study meets the yield" in rec["text"]
    worst = rec["worst_tolerance"]["parameter"]
    assert worst in PARAMETERS and PARAMETERS[worst][1] in rec["text"]
    assert best["yield"] == pytest.approx(rs.task_rows["yield"].max())
    assert best["yield"] <= sr.ranked["yield"].max()
    assert rec["binding_constraint"]["constraint"] in rec["text"] or "fails most often" in rec["text"]


@pytest.mark.slow
def test_the_papers_design_is_a_reference_with_its_own_yield(paper):
    study, sr, rs = paper
    refs = rs.recommendation["reference_designs"]
    assert [r["name"] for r in refs] == ["paper"]
    r = refs[0]
    assert r["bender"] == "CMBR08" and r["A_r0_mm2"] == pytest.approx(0.1) and r["d_mm"] == pytest.approx(1.0)
    assert r["x0_mm"] == pytest.approx(0.05793, abs=5e-6)  # Table 3's fail-safe x0
    # its yield recomputed on the same samples one at a time through the design core
    # (evaluate_arrays, whose null leakage solves the floating valve's balance by bisection), not
    # by the compiled kernel that made it
    tol = study_tolerances(study)
    b = list(study.catalog)
    i = [x.name for x in b].index("CMBR08")
    st = study.stage()
    s = draw_samples(tol, st, b)
    ok, _, _ = design_core_samples(
        st, b, 1e-7, 1e-3, i, r["x0_mm"] * 1e-3, s, tol.q_null_max, tol.fail_safe_factor
    )
    assert r["yield"] == pytest.approx(np.mean(ok), abs=1.5 / s.n)  # one sample at a bisection tie
    assert 0 < np.mean(ok) < 1  # samples on both sides: the check can tell
    assert "Reference design paper" in rs.recommendation["text"]


@pytest.mark.slow
def test_drive_yields_repeat_the_rankings_yield_at_the_bound(paper):
    """The confirmed table's yields through the ranking's samples: at the bound drive (100 V)
    ``yield_drive`` is the ranked table's ``yield`` of the same design; a smaller drive leaves a
    smaller remnant and never a lower yield; no measured drive gives NaN, a bender outside the
    catalog NaN for both; the recommendation quotes the drive figures with the test named."""
    import math

    from explorer.analysis.designs.drive_remnant import drive_columns

    study, sr, rs = paper
    cand = rs.task_rows.iloc[:1]
    design = {c: cand[c].iloc[0] for c in ("rank", "bender", "A_r0_mm2", "d_mm", "x0_mm", "q_null_lpm")}
    rows = pd.DataFrame(
        [{**design, "repeats_at_1mm": 3, "V_amp_max_V_at_1mm": v} for v in (100.0, 40.0, math.nan)]
        + [{**design, "bender": "NOT_A_BENDER", "repeats_at_1mm": 3, "V_amp_max_V_at_1mm": 60.0}]
    )
    out = rs.drive_yields(drive_columns(study, rows))
    y, yd = out["yield"].to_numpy(), out["yield_drive"].to_numpy()
    ranked_yield = float(sr.ranked.loc[sr.ranked["rank"] == design["rank"], "yield"].iloc[0])
    assert y[0] == pytest.approx(ranked_yield, abs=1e-12) and yd[0] == pytest.approx(ranked_yield, abs=1e-12)
    assert yd[1] >= y[1] and out["remnant_drive_V"].iloc[1] < out["remnant_drive_V"].iloc[0]
    assert np.isnan(yd[2]) and y[2] == pytest.approx(ranked_yield, abs=1e-12)
    assert np.isnan(y[3]) and np.isnan(yd[3]) and out["drive_test"].iloc[3] == ""
    # the loop's own state at null, where a history gave it, takes the drive's place: at the
    # bound's remnant it is the ranked yield again, whatever the drive
    looped = out.drop(columns=["yield", "yield_drive"]).iloc[[1, 1]].copy()
    looped["V_null_loop_V"] = [out["remnant_drive_V"].iloc[0], 60.0]
    yl = rs.drive_yields(looped)["yield_drive"].to_numpy()
    assert yl[0] == pytest.approx(ranked_yield, abs=1e-12)
    assert yl[1] < ranked_yield <= yd[1]  # 60 V at the bender lifts the valve: the check binds
    best = {**cand.iloc[0].to_dict(), **out.iloc[1].to_dict()}
    from explorer.analysis.robust.recommendation import recommend

    rec = recommend(
        pd.DataFrame([best]),
        min_yield=rs.result.ranking.min_yield,
        met=rs.result.ranking.met,
        tol=rs.result.tolerances,
    )
    assert any(
        "1mm test drives the amplifiers to 40.0 V" in t and "q_null_lpm_at_1mm" in t for t in rec["sentences"]
    )


def test_drive_sentence_names_the_compensation_offset_when_there_is_one():
    """With a controller offset at null the drive sentence says so and calls the figure an upper
    estimate; without one it speaks of the remnant alone."""
    from explorer.analysis.robust.recommendation import _drive_sentence

    base = {"drive_test": "1mm", "V_drive_max_V": 76.7, "remnant_drive_V": 6.85, "q_null_drive_lpm": 0.0485}
    with_off = _drive_sentence({**base, "V_offset_null_V": 2.11, "yield_drive": 0.29})
    without = _drive_sentence({**base, "V_offset_null_V": 0.0, "yield_drive": 0.52})
    assert "dead-band compensation holds 2.11 V" in with_off and "upper estimate" in with_off
    assert "29.0%" in with_off and "q_null_lpm_at_1mm" in with_off
    assert "compensation" not in without and "with that remnant" in without
    assert _drive_sentence({"drive_test": "", "V_drive_max_V": float("nan")}) is None
    # with the loop's own state at null (from the drive test's history) that figure leads
    loop = {
        **base,
        "V_offset_null_V": 2.11,
        "yield_drive": 0.38,
        "q_null_loop_lpm": 0.0292,
        "V_null_loop_V": 7.01,
    }
    s = _drive_sentence(loop)
    assert "At the bender state its loop left at null" in s and "steady 7.01 V" in s
    assert "0.0292 L/min per valve and the yield 38.0% (q_null_loop_lpm" in s and "q_null_lpm_at_1mm" in s
    assert "from the drive and the offset alone it reads 0.0485 L/min (q_null_drive_lpm)" in s
    assert "upper estimate" not in s  # the loop's figure may lie above the drive's
    assert "compensation" not in _drive_sentence({**loop, "V_offset_null_V": 0.0})
