"""``explorer calibrate`` end to end with a parameter the data do not determine (the normal case):
it exits 0, writes every file, keeps the undetermined value at the study's in the calibrated
study, and its hold-out line quotes the calibrated study's own prediction (checked against an
independent simulation of that study). The file lists five parameters for two fitted data;
``--params xi`` must be applied before that count is checked."""

import json
import math
import re
from pathlib import Path

import pytest

from explorer.analysis.calibration.fitting import measured_system
from explorer.cli.commands import main
from explorer.inputs.study import load_study
from explorer.physics.transient import StepTest, simulate

ROOT = Path(__file__).resolve().parents[2]

CAL = """
[design]
A_r0 = "0.1 mm^2"
d = "1 mm"
bender = "CMBR08"
x0 = "fail-safe"

[fit]
parameters = ["filter_coefficient", "bw_dv", "xi", "omega_n", "air_fraction"]
starts = 1
max_nfev = 4
holdout = ["step_0.7mm"]

[[test]]
name = "step_0.3mm"
step = "0.3 mm"

[[test]]
name = "step_0.7mm"
step = "0.7 mm"

[[metric]]
test = "step_0.3mm"
metric = "rise_time_ms"
value = 4.439
uncertainty = 0.2

[[metric]]
test = "step_0.3mm"
metric = "overshoot_pct"
value = 0.4108
uncertainty = 0.5

[[metric]]
test = "step_0.7mm"
metric = "rise_time_ms"
value = 5.091
uncertainty = 0.2
"""


@pytest.mark.slow
def test_calibrate_an_undetermined_parameter_on_the_command_line(tmp_path, capsys):
    cal = tmp_path / "cal.toml"
    cal.write_text(CAL)
    out = tmp_path / "out"
    args = ["calibrate", str(ROOT / "studies" / "paper.toml"), "--data", str(cal), "--out", str(out)]
    # five parameters, two fitted data: refused without --params (a clear one-line error)
    assert main(args + ["--jobs", "1"]) != 0
    err = capsys.readouterr().err
    assert "5 parameters but only 2 data" in err
    rc = main(args + ["--params", "xi", "--jobs", "1", "--json"])
    rec = json.loads(capsys.readouterr().out)
    assert rc == 0
    for f in (
        "calibration.html",
        "parameters.csv",
        "residuals.csv",
        "consequences.csv",
        "calibration.json",
        "calibrated_study.toml",
    ):
        assert (out / f).is_file(), f
    assert rec["undetermined"] == ["xi"]
    assert "correlation_statements" in rec
    text = (out / "calibrated_study.toml").read_text()
    assert text.startswith("# calibration: not determined by the data, kept at the study's value: xi")
    study = load_study(ROOT / "studies" / "paper.toml")
    new = load_study(out / "calibrated_study.toml")
    assert new.name == "paper_calibrated"
    assert new.amplifier.xi == study.amplifier.xi
    # the hold-out line quotes the calibrated study's own prediction ...
    (line,) = rec["holdout_summary"]["lines"]
    quoted = float(re.search(r"calibrated study ([-\d.e+]+)", line).group(1))
    system = measured_system(new, {"A_r0": 1e-7, "d": 1e-3, "bender": "CMBR08", "x0": "fail-safe"})
    own = simulate(system, StepTest(step=0.7e-3, repeats=new.tests.step_repeats)).metrics["rise_time_ms"]
    assert math.isclose(quoted, own, rel_tol=1e-3), (line, own)
    # ... with its range over xi's interval (the whole range: undetermined) beside it
    lo, hi = (
        float(v) for v in re.search(r"; ([-\d.e+]+) to ([-\d.e+]+) across the undetermined", line).groups()
    )
    assert lo <= own <= hi
