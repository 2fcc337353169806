"""``explorer calibrate`` end to end: a calibrated study every command reads; a one-line user error."""

from __future__ import annotations

import csv
import math
import tomllib

from helpers.paths import ROOT

from explorer.cli.commands import main
from explorer.inputs.study import load_study

EXAMPLE = ROOT / "studies" / "calibration" / "paper_rig.toml"


def test_cli_writes_a_calibrated_study_every_command_reads(tmp_path, capsys, study):
    data = tomllib.loads(EXAMPLE.read_text())
    cal = tmp_path / "cal.toml"
    metrics = (ROOT / "studies" / "calibration" / "paper_rig_metrics.csv").resolve()
    cal.write_text(
        EXAMPLE.read_text()
        .replace('file = "paper_rig_metrics.csv"', f'file = "{metrics}"')
        .replace(
            'parameters = ["filter_coefficient", "bw_dv", "xi", "omega_n"]',
            'parameters = ["filter_coefficient"]\nprofile = "none"\nmax_nfev = 8',
        )
        .replace("starts = 2", "starts = 1")
    )
    assert data["fit"]["holdout"] == ["step_0.7mm"]
    out = tmp_path / "out"
    rc = main(
        [
            "calibrate",
            str(ROOT / "studies" / "paper.toml"),
            "--data",
            str(cal),
            "--out",
            str(out),
            "--jobs",
            "1",
        ]
    )
    text = capsys.readouterr().out
    assert rc == 0
    assert "hold-out prediction (step_0.7mm)" in text
    for f in (
        "calibration.html",
        "parameters.csv",
        "residuals.csv",
        "consequences.csv",
        "calibration.json",
        "calibrated_study.toml",
    ):
        assert (out / f).is_file(), f
    new = load_study(out / "calibrated_study.toml")
    assert new.name == "paper_calibrated"
    fitted = float(next(csv.DictReader(open(out / "parameters.csv")))["estimate"])
    assert math.isclose(new.controller.filter_coefficient, fitted, rel_tol=1e-5)
    assert new.controller.filter_coefficient != study.controller.filter_coefficient
    assert "# calibrated" in (out / "calibrated_study.toml").read_text()  # comments and layout kept
    assert "# The paper's study" in (out / "calibrated_study.toml").read_text()


def test_cli_user_error_is_one_line(tmp_path, capsys):
    bad = tmp_path / "cal.toml"
    bad.write_text('[design]\nA_r0 = "0.1 mm^2"\nd = "1 mm"\nbender = "CMBR08"\n[fit]\nparameters = ["N"]\n')
    rc = main(
        ["calibrate", str(ROOT / "studies" / "paper.toml"), "--data", str(bad), "--out", str(tmp_path / "o")]
    )
    err = capsys.readouterr().err
    assert rc == 2
    assert err.count("\n") == 1 and "unknown parameter 'N'" in err
    assert not (tmp_path / "o").exists()
