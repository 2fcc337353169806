"""Section [requirements] (explorer.inputs.study.requirements): one clear line for every
malformed bound, the defaults in force relative to the stroke, switching them off and overriding."""

import pytest
from helpers.study_files import load

from explorer.core.errors import StudyError
from explorer.inputs.study.requirements import DEFAULT_REQUIREMENTS, requirements_lines, study_requirements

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
