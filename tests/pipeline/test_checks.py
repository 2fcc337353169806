"""The requirement checks (explorer.pipeline.checks): NaN fails, no requirement in force is
'unchecked', never 'pass'; real runs of the paper's study without [requirements]."""

import inspect
import json
import math

import pandas as pd
import pytest
from helpers.paths import ROOT

import explorer
from explorer.inputs.study import study_sections
from explorer.inputs.study.requirements import STEADY_WINDOW, Requirement, study_requirements
from explorer.physics.transient.metrics import step_metrics
from explorer.pipeline import run_pipeline
from explorer.pipeline.checks import design_status, design_verdicts


def test_verdicts_nan_fails_and_nothing_is_unchecked():
    r = Requirement("rise_time_ms", "0.3mm", max=7.0)
    assert r.verdict(5.0)[0] == "met" and r.verdict(8.0)[0] == "failed"
    assert r.verdict(math.nan) == ("not reached", "set point never reached")
    assert Requirement("settling_time_ms", "0.7mm", max=15.0).verdict(math.nan)[1] == "never settled"
    v = design_verdicts({"0.3mm": {"rise_time_ms": math.nan}}, {"0.3mm": True}, [r])
    assert design_status(True, v) == "fail"
    assert design_status(True, []) == "unchecked" and design_status(False, v) == "error"
    # the window the settling default leaves is the one the metrics average over
    assert inspect.signature(step_metrics).parameters["average_time"].default == STEADY_WINDOW


# ---- real runs ----------------------------------------------------------------------------


def _paper_without_requirements(tmp_path, extra=""):
    """The paper's study, no [requirements] (and no optimiser), on a small grid around its design,
    with the paper's own design confirmed beside the ranked ones (when the study names it)."""
    full = (ROOT / "studies" / "paper.toml").read_text()
    text = full[: full.index("[requirements]")]
    if "[[reference_designs]]" in full:
        text += full[full.index("[[reference_designs]]") :]
    text = text.replace(
        'A_r0 = { min = "0.05 mm^2", max = "0.4 mm^2", n = 141, scale = "lin" }',
        'A_r0 = ["0.1 mm^2", "0.15 mm^2"]',
    )
    text = text.replace(
        'd = { min = "0.4 mm", max = "1.6 mm", n = 121, scale = "lin" }', 'd = ["0.8 mm", "1 mm"]'
    )
    text = text.replace('benders = "all"', 'benders = ["CMBR07", "CMBR08"]').replace("top_k = 5", "top_k = 3")
    sections = {spec.name for _, spec in study_sections()}
    if "tuning" in sections:
        text += '\n[tuning]\nmode = "fixed"\n'  # the paper's gains, whose error split hunts
    if "unknowns" in sections:
        text += "\n[unknowns]\nenabled = false\n"  # the nominal model only: these tests are on its verdicts
    if "search" in sections:
        text += "\n[search]\nenabled = false\n"  # the top_k confirmed once: these tests are on the checks
    p = tmp_path / "paper_small.toml"
    p.write_text(text + extra)
    return explorer.load_study(p)


@pytest.mark.slow
def test_paper_study_without_requirements_is_checked_against_the_defaults(tmp_path):
    study = _paper_without_requirements(tmp_path)
    res = run_pipeline(study, tmp_path / "out", backend="serial", report=False)
    c = pd.read_csv(tmp_path / "out" / "confirmed.csv")
    reqs = study_requirements(study)
    # 6 defaults at each of 4 steps, null leakage and phase lag at each of 2 sines
    assert len(c) >= 2 and c["success"].all() and len(reqs) == 6 * 4 + 2 * 2
    for _, row in c.iterrows():
        # every row says which default requirements it met or failed
        assert row["n_requirements"] == len(reqs)
        met = [] if pd.isna(row["requirements_met"]) else row["requirements_met"].split("; ")
        failed = [] if pd.isna(row["failed_requirements"]) else row["failed_requirements"].split("; ")
        assert len(met) + len(failed) == len(reqs) == row["n_met"] + len(failed)
        # no row passes with a NaN metric that a requirement bounds
        nan = [r.name for r in reqs if not math.isfinite(row[f"{r.metric}_at_{r.test}"])]
        if nan:
            assert row["confirmed_status"] == "fail"
            for name in nan:
                assert any(f.startswith(name + ":") and ("never" in f or "no finite" in f) for f in failed)
        assert row["confirmed_status"] == ("pass" if not failed else "fail")
    # a hunting design fails on ripple or settling at the test where it hunts
    hunts = [
        (row, lab)
        for _, row in c.iterrows()
        for lab in ("0.3mm", "0.5mm", "0.7mm", "1mm")
        if row[f"hunting_at_{lab}"] and row[f"hunting_amplitude_um_at_{lab}"] > 20
    ]
    assert hunts, "the paper's error split hunts at 0.7 mm on the paper's design"
    for row, lab in hunts:
        assert (
            f"hold_ripple_um_at_{lab}:" in row["failed_requirements"]
            or f"settling_time_ms_at_{lab}:" in row["failed_requirements"]
        )
    # the virgin step beside the last repeat's
    assert {"rise_time_ms_first_at_0.3mm", "rise_time_ms_worst_at_0.3mm", "threshold_um"} <= set(c.columns)
    # the requirements in force are written down with the run
    js = json.loads((tmp_path / "out" / "study.json").read_text())
    eff = {r["requirement"] for r in js["effective_requirements"]}
    assert eff == {r.name for r in reqs}
    v = pd.read_csv(tmp_path / "out" / "requirements.csv")
    assert len(v) == len(c) * len(reqs) and set(v["verdict"]) <= {"met", "failed", "not reached"}
    assert res.n_failures == 0


@pytest.mark.slow
def test_no_requirement_in_force_is_unchecked_never_pass(tmp_path):
    study = _paper_without_requirements(tmp_path, "[requirements]\ndefaults = false\n")
    run_pipeline(study, tmp_path / "out", backend="serial", report=False, confirm_top=1)
    c = pd.read_csv(tmp_path / "out" / "confirmed.csv")
    assert len(c) and (c["confirmed_status"] == "unchecked").all() and not c["requirements_pass"].any()
