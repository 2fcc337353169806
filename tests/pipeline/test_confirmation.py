"""The confirmation table (explorer.pipeline.confirmation): the confirmed designs' metrics and
verdicts, one source rule for confirmed.csv and requirements.csv, the threshold rounded to its
bisection."""

import math

import pandas as pd
import pytest

from explorer.inputs.study.requirements import Requirement
from explorer.pipeline import run_pipeline


def test_confirmed_table_and_requirements(tmp_path, small_study):
    study = small_study()
    res = run_pipeline(study, tmp_path / "out", backend="serial", report=False)
    c = pd.read_csv(tmp_path / "out" / "confirmed.csv")
    assert len(c) == 2 and c["success"].all()
    for col in [
        "qvr_max_lpm",
        "stroke_margin_um",
        "rise_time_ms_at_1mm",
        "overshoot_pct_at_1mm",
        "q_null_lpm_at_1mm",
        "phase_lag_deg_at_50Hz",
        "requirements_pass",
        "failed_requirements",
    ]:
        assert col in c.columns
    # the 1-degree phase-lag requirement cannot be met: it is named as the failing one
    assert not c["requirements_pass"].any()
    assert c["failed_requirements"].str.contains("phase_lag_deg_at_50Hz").all()
    ranked = pd.read_csv(tmp_path / "out" / "ranked.csv")
    assert (
        list(ranked["confirmed"].iloc[:2]) == ["fail", "fail"] and ranked["confirmed"].iloc[2:].isna().all()
    )
    assert res.n_failures == 0


def test_reference_designs_have_the_same_source_in_confirmed_and_requirements_csv():
    """requirements.csv labelled a [[reference_designs]] row (negative rank) ``source = sweep``
    while confirmed.csv said ``reference``: one rule (confirm.design_source) for both."""
    from explorer.pipeline.confirmation import confirm, confirm_verdicts, design_source
    from explorer.pipeline.robustness import REFERENCE_SOURCE
    from explorer.pipeline.tasks import OPTIMUM_RANK, Task

    cols = {
        "bender": "CMBR08",
        "A_r0_mm2": 0.1,
        "d_mm": 1.0,
        "x0_mm": 0.058,
        "x_max_mm": 1.0,
        "qvr_max_lpm": 1.0,
        "stroke_margin_um": 10.0,
        "force_margin_N": 1.0,
        "q_null_lpm": 0.1,
        "pareto_rank": 1,
    }
    lookup = pd.DataFrame([{"rank": 1, **cols}, {"rank": -1, **cols}])
    optimum = dict(cols)
    tasks = [Task(f"k{r}", r, "0.3mm", None, None) for r in (1, -1, OPTIMUM_RANK)]
    results = {t.key: {"success": True, "message": "ok", "metrics": {"rise_time_ms": 5.0}} for t in tasks}
    reqs = [Requirement("rise_time_ms", "0.3mm", max=7.0)]
    c = confirm(lookup, results, tasks, reqs, optimum=optimum)
    v = confirm_verdicts(lookup, results, tasks, reqs, optimum=optimum)
    want = {1: "sweep", -1: REFERENCE_SOURCE, OPTIMUM_RANK: "optimiser"}
    assert dict(zip(c["rank"], c["source"])) == want
    assert dict(zip(v["rank"], v["source"])) == want
    assert design_source(-2) == "reference" and design_source(OPTIMUM_RANK) == "sweep"


def test_threshold_is_rounded_to_the_resolution_of_its_bisection():
    """confirmed.csv printed the threshold to 8 digits (54.06227418 um); the bisection's bracket
    is a few um wide, so the digits below its width are noise."""
    from explorer.pipeline.confirmation import bracket_rounded

    assert bracket_rounded(54.06227418, 51.50253) == (54.0, 52.0)
    assert bracket_rounded(1.0, 0.0) == (1.0, 0.0)  # the lowest step resolved
    assert bracket_rounded(7.123456, 6.9) == pytest.approx((7.1, 6.9))
    up, low = bracket_rounded(math.nan, 500.0)  # not even the largest step
    assert math.isnan(up) and low == 500.0
