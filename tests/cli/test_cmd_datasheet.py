"""``explorer datasheet`` end to end (issue 13 contract): datasheet.html, datasheet.json and
frequency_response.csv with the contract's keys and columns; one-line errors."""

from __future__ import annotations

import csv
import json

import pytest
from helpers.cli import run_cli
from helpers.paths import PAPER

#: the paper's design on the command line
PAPER_DESIGN = ("--Ar0", "0.1", "--d", "1", "--bender", "CMBR08")


@pytest.mark.slow
def test_cli_writes_the_contract_files(tmp_path):
    out = tmp_path / "ds"
    r = run_cli(
        "datasheet", PAPER, *PAPER_DESIGN, "--out", out,
        "--amplitudes", "5,90", "--frequencies", "5,50,200,400", "--backend", "serial",
    )  # fmt: skip
    assert r.returncode in (0, 3), r.stderr
    assert "rise time" in r.stdout and "reference valve" in r.stdout
    for name in ("datasheet.html", "datasheet.json", "frequency_response.csv"):
        assert (out / name).is_file()
    s = json.loads((out / "datasheet.json").read_text())
    for key in (
        "amplitudes",
        "hysteresis_pct",
        "threshold_pct",
        "q_null_lpm",
        "quiescent_flow_max_lpm",
        "flow_gain_null_lpm_per_mm",
        "linearity_error_pct",
        "symmetry_error_pct",
        "rise_time_ms",
        "transfer_function",
    ):
        assert key in s, key
    assert [a["amplitude_pct"] for a in s["amplitudes"]] == [5.0, 90.0]
    assert {"amplitude_pct", "amplitude_mm", "f_minus3dB_Hz", "f_minus90deg_Hz"} <= set(s["amplitudes"][0])
    # the gains it was measured with: the study's [controller] (no --tune), and, as the paper study
    # tunes each design in explorer run ([tuning] mode = "auto"), a note saying so
    assert s["controller"]["source"] == "fixed" and s["controller"]["K_p_V_per_mm"] == pytest.approx(9.0)
    assert "--tune" in s["controller"]["note"] and "controller (fixed: the study's [controller])" in r.stdout
    # the null leakage after motion, said where
    assert "after the last return to zero" in s["q_null_measured"]
    assert {"omega_n_rad_s", "zeta"} <= set(s["transfer_function"])
    assert s["reference"]["rise_time_ms"] == 7.0 and s["reference"]["pilot_leakage_lpm"] == 0.6
    with open(out / "frequency_response.csv") as f:
        header = next(csv.reader(f))
    assert header[:4] == ["amplitude_pct", "frequency_Hz", "amplitude_ratio_db", "phase_lag_deg"]


def test_cli_bad_amplitude_is_one_line(tmp_path):
    r = run_cli("datasheet", PAPER, *PAPER_DESIGN, "--out", tmp_path, "--amplitudes", "5,abc")
    assert r.returncode == 2
    assert "--amplitudes" in r.stderr and "Traceback" not in r.stderr


def test_cli_amplitude_over_100_says_percent_once(tmp_path):
    """The message said "%%" (argparse's escape, in a message argparse does not format)."""
    import contextlib
    import io

    from explorer.cli import main

    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        rc = main(
            [
                "datasheet",
                str(PAPER),
                "--Ar0",
                "0.1",
                "--d",
                "1",
                "--bender",
                "CMBR08",
                "--out",
                str(tmp_path),
                "--amplitudes",
                "5,150",
            ]
        )
    assert rc == 2
    assert "% of the stroke, at most 100" in err.getvalue() and "%%" not in err.getvalue()
