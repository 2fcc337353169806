"""Section [tests] (explorer.inputs.study.tests): the tests follow the stroke; an explicit step
beyond it fails only where tests run."""

import pytest
from helpers.paths import ROOT
from helpers.study_files import load

import explorer
from explorer.core.errors import StudyError
from explorer.inputs.study.tests import resolve_tests
from explorer.pipeline import run_pipeline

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
