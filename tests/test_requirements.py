"""[tests] relative to the stroke and [requirements] with defaults: parsing (one clear line for
every malformed bound), the requirements in force, honest verdicts (NaN fails, no requirement is
'unchecked', never 'pass'), and real runs of the paper's study without [requirements]."""

import inspect
import json
import math
from pathlib import Path

import pandas as pd
import pytest

import explorer
from explorer.core.errors import StudyError
from explorer.inputs.study import study_sections
from explorer.inputs.study.requirements import (
    DEFAULT_REQUIREMENTS,
    STEADY_WINDOW,
    Requirement,
    requirements_lines,
    study_requirements,
)
from explorer.inputs.study.tests import resolve_tests
from explorer.physics.transient.metrics import step_metrics
from explorer.pipeline import run_pipeline
from explorer.pipeline.checks import design_status, design_verdicts

ROOT = Path(__file__).resolve().parent.parent


def load(tmp_path, text, name="s"):
    p = tmp_path / f"{name}.toml"
    p.write_text(f'[study]\nname = "{name}"\n' + text)
    return explorer.load_study(p)


# ---- [requirements] parsing -------------------------------------------------------------


@pytest.mark.parametrize(
    "value, fragment",
    [
        ('"<= 7e"', "is not a bound"),
        ('"<= ."', "is not a bound"),
        ('"<= +-"', "is not a bound"),
        ('"<= 1e999"', "finite"),
        ('"about 7"', "is not a bound"),
        ("{min = 5, max = 1}", "min = 5 is above max = 1"),
        ("{}", "bounds nothing"),
        ("{max = nan}", "must be a finite number"),
        ("{max = inf}", "must be a finite number"),
        ('{max = "7"}', "is not a number"),
        ("{maximum = 7}", "unknown key 'maximum'"),
        ("true", "is not a bound"),
    ],
)
def test_malformed_bounds_are_one_clear_line(tmp_path, value, fragment):
    with pytest.raises(StudyError) as exc:
        load(tmp_path, f"[requirements]\nrise_time_ms = {value}\n")
    msg = str(exc.value)
    assert fragment in msg and "\n" not in msg
    assert "[requirements].rise_time_ms" in msg and "s.toml" in msg
    assert "write a bound such as" in msg  # says what is allowed


def test_off_needs_a_default_and_unknown_metrics_are_named(tmp_path):
    with pytest.raises(StudyError, match="has none; the defaults are"):
        load(tmp_path, '[requirements]\nfall_time_ms = "off"\n')
    with pytest.raises(StudyError, match="did you mean 'rise_time_ms'"):
        load(tmp_path, '[requirements]\nrise_tme_ms = "<= 7"\n')


# ---- [tests] relative to the stroke -------------------------------------------------------


def test_default_tests_follow_the_stroke(tmp_path):
    study = load(tmp_path, '[main_stage]\nmax_stroke = "0.8 mm"\n')
    tests = resolve_tests(study)
    # 30, 50, 70, 100 % of 0.8 mm and a 0.8 mm sine (the paper's tests scaled to the stroke)
    assert tests.steps == pytest.approx([0.24e-3, 0.4e-3, 0.56e-3, 0.8e-3], rel=1e-12)
    assert tests.sine_amplitude == pytest.approx(0.8e-3, rel=1e-12)
    assert tests.labels == ["0.24mm", "0.4mm", "0.56mm", "0.8mm", "50Hz", "100Hz"]
    assert tests.step_repeats == 3
    # on the paper's 1 mm stroke: exactly the paper's tests
    paper = resolve_tests(explorer.load_study(ROOT / "studies" / "paper.toml"))
    assert paper.labels == ["0.3mm", "0.5mm", "0.7mm", "1mm", "50Hz", "100Hz"]


def test_percentages_and_the_stroke_follow_replace(tmp_path):
    study = load(tmp_path, '[tests]\nsteps = ["25 %", "0.5 mm"]\nsine_amplitude = "50 %"\n')
    ms = study.main_stage
    smaller = study.replace(main_stage=type(ms)(**{**ms.__dict__, "max_stroke": 0.6e-3}))
    tests = resolve_tests(smaller)
    assert tests.steps == pytest.approx([0.15e-3, 0.5e-3]) and tests.sine_amplitude == pytest.approx(0.3e-3)
    # the resolved form reads back the same
    again = explorer.inputs.study.study_from_dict(study.resolved(), "<resolved>")
    assert again.resolved() == study.resolved()


def test_explicit_step_beyond_the_stroke_fails_only_where_tests_run(tmp_path):
    text = '[main_stage]\nmax_stroke = "0.6 mm"\n[tests]\nsteps = ["0.7 mm"]\n'
    study = load(tmp_path, text)  # loads: evaluate, optimise, maps, catalog run no test
    explorer.evaluate(study, A_r0="0.1 mm^2", d="1 mm", bender="CMBR08")
    with pytest.raises(StudyError) as exc:
        resolve_tests(study)
    assert "given in the study" in str(exc.value) and "[tests].steps[0]" in str(exc.value)
    with pytest.raises(StudyError, match="given in the study"):
        run_pipeline(study, tmp_path / "out", backend="serial", report=False)


# ---- the requirements in force ----------------------------------------------------------


def test_defaults_in_force_relative_to_the_stroke(tmp_path):
    study = load(tmp_path, '[main_stage]\nmax_stroke = "0.8 mm"\n')
    reqs = {r.name: r for r in study_requirements(study)}
    assert {d.key for d in DEFAULT_REQUIREMENTS} == {r.metric for r in reqs.values()}
    assert all(r.origin == "default" and r.reason for r in reqs.values())
    # ripple 2 % and steady-state error 1 % of the 0.8 mm stroke, at every step
    for lab in ("0.24mm", "0.4mm", "0.56mm", "0.8mm"):
        assert reqs[f"hold_ripple_um_at_{lab}"].max == pytest.approx(16.0)
        sse = reqs[f"steady_state_error_um_at_{lab}"]
        assert (sse.min, sse.max) == pytest.approx((-8.0, 8.0))
        assert reqs[f"settling_time_ms_at_{lab}"].max == pytest.approx(15.0)  # 20 ms hold - 5 ms window
    # null leakage after every test, sines included; phase lag at every sine
    assert {
        "q_null_lpm_at_50Hz",
        "q_null_lpm_at_100Hz",
        "phase_lag_deg_at_50Hz",
        "phase_lag_deg_at_100Hz",
    } <= set(reqs)
    assert "rise_time_ms_at_50Hz" not in reqs
    assert all(len(line) <= 120 for line in requirements_lines(tuple(reqs.values())))


def test_switching_defaults_off_and_overriding(tmp_path):
    study = load(
        tmp_path,
        '[requirements]\novershoot_pct = false\nrise_time_ms_at_0.3mm = "off"\n'
        'hold_ripple_um = "<= 5"\nsettling_time_ms_at_1mm = "<= 9"\n',
    )
    reqs = {r.name: r for r in study_requirements(study)}
    assert not any(r.metric == "overshoot_pct" for r in reqs.values())
    assert "rise_time_ms_at_0.3mm" not in reqs and "rise_time_ms_at_0.5mm" in reqs
    assert all(
        reqs[f"hold_ripple_um_at_{lab}"].max == 5 and reqs[f"hold_ripple_um_at_{lab}"].origin == "study"
        for lab in ("0.3mm", "0.5mm", "0.7mm", "1mm")
    )
    assert reqs["settling_time_ms_at_1mm"].max == 9 and reqs["settling_time_ms_at_0.7mm"].max == 15
    only = load(tmp_path, '[requirements]\ndefaults = false\nphase_lag_deg_at_50Hz = "<= 45"\n', "only")
    assert [r.name for r in study_requirements(only)] == ["phase_lag_deg_at_50Hz"]
    # a bound naming a test the study does not run, or a metric that test does not report: where
    # the tests run (the study still loads for evaluate, optimise, maps, catalog)
    with pytest.raises(StudyError, match="no test '2mm'.*0.3mm, 0.5mm"):
        study_requirements(load(tmp_path, '[requirements]\nrise_time_ms_at_2mm = "<= 7"\n', "bad"))
    with pytest.raises(StudyError, match="step test does not report 'phase_lag_deg'"):
        study_requirements(load(tmp_path, '[requirements]\nphase_lag_deg_at_1mm = "<= 45"\n', "bad2"))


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
    p = tmp_path / "paper_small.toml"
    p.write_text(text + extra)
    return explorer.load_study(p)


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


def test_no_requirement_in_force_is_unchecked_never_pass(tmp_path):
    study = _paper_without_requirements(tmp_path, "[requirements]\ndefaults = false\n")
    run_pipeline(study, tmp_path / "out", backend="serial", report=False, confirm_top=1)
    c = pd.read_csv(tmp_path / "out" / "confirmed.csv")
    assert len(c) and (c["confirmed_status"] == "unchecked").all() and not c["requirements_pass"].any()


def test_reference_designs_have_the_same_source_in_confirmed_and_requirements_csv():
    """requirements.csv labelled a [[reference_designs]] row (negative rank) ``source = sweep``
    while confirmed.csv said ``reference``: one rule (confirm.design_source) for both."""
    from explorer.pipeline.confirmation import confirm, confirm_verdicts, design_source
    from explorer.pipeline.robust_stage import REFERENCE_SOURCE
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
