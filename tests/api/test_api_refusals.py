"""The API refuses what the command line refuses, with the same StudyError: a step or a sine
amplitude beyond the study's stroke (it ran and returned NaN)."""

from __future__ import annotations

from pathlib import Path

import pytest

import explorer.api as api
from explorer.core.errors import StudyError
from explorer.inputs.study import load_study

ROOT = Path(__file__).resolve().parents[2]
DESIGN = {"A_r0": "0.1 mm^2", "d": "1 mm", "bender": "CMBR08"}


@pytest.fixture(scope="module")
def half_mm(tmp_path_factory):
    p = tmp_path_factory.mktemp("s") / "half.toml"
    p.write_text('[main_stage]\nmax_stroke = "0.5 mm"\n', encoding="utf-8")  # default tests scale with it
    return p


@pytest.mark.parametrize(
    "test, option",
    [
        (lambda: api.StepTest(step="1 mm"), ["--step", "1 mm"]),
        (lambda: api.SineTest(frequency=50.0, amplitude="0.6 mm"), ["--sine", "50", "--amplitude", "0.6 mm"]),
        (lambda: api.StepTest(step=-1e-4), ["--step", "-0.1"]),
    ],
)
def test_simulate_refuses_a_test_beyond_the_stroke_as_the_command_line_does(half_mm, capsys, test, option):
    from explorer.cli.commands import main

    study = load_study(half_mm)
    with pytest.raises(StudyError, match=r"at most the stroke, 0\.5 mm"):
        api.simulate(study, DESIGN, test())
    try:  # refused by the command's check, or by argparse for a negative number (exit status 2 both)
        code = main(["simulate", str(half_mm), "--bender", "CMBR08", "--Ar0", "0.1", "--d", "1", *option])
    except SystemExit as exc:
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2 and "error" in err


def test_simulate_still_runs_a_step_within_the_stroke(half_mm):
    res = api.simulate(load_study(half_mm), DESIGN, api.StepTest(step="0.5 mm", repeats=1))
    assert res.success


def test_the_apis_design_ranges_are_the_command_lines():
    from explorer.cli.options import QUANTITY_OPTIONS, SLACK

    assert api.DESIGN_SLACK == SLACK
    for name, opt in (("A_r0", "--Ar0"), ("d", "--d"), ("x0", "--x0")):
        q = QUANTITY_OPTIONS[opt]
        unit, _, lo, hi = api.DESIGN_RANGES[name]
        assert (unit, lo, hi) == (q.unit, q.low, q.high)


@pytest.mark.parametrize(
    "kw, option",
    [({"d": "1e-300 mm"}, ["--d", "1e-300 mm"]), ({"A_r0": "1e300 mm^2"}, ["--Ar0", "1e300 mm^2"])],
)
def test_evaluate_and_simulate_refuse_an_implausible_design_as_the_command_line_does(capsys, kw, option):
    from explorer.cli.commands import main

    study = load_study(ROOT / "studies" / "paper.toml")
    design = {**DESIGN, **kw}
    with pytest.raises(StudyError, match="is not a plausible"):
        api.evaluate(study, **design)
    with pytest.raises(StudyError, match="is not a plausible"):
        api.simulate(study, design, api.StepTest(step="0.5 mm"))
    base = {"--Ar0": "0.1", "--d": "1"}
    base[option[0]] = option[1]
    argv = ["evaluate", str(ROOT / "studies" / "paper.toml"), "--bender", "CMBR08"]
    argv += [x for kv in base.items() for x in kv]
    assert main(argv) == 2 and "is not a plausible" in capsys.readouterr().err
