"""Issue 13 contract: `explorer datasheet STUDY --Ar0 --d --bender --out DIR` writes datasheet.html,
datasheet.json and frequency_response.csv with the contract's keys and columns; `explorer run`
writes the recommended design's datasheet when the study has a [datasheet] table; the pipeline's
backends give the same datasheet value for value. Coarse grids keep it fast."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from explorer.inputs.study import study_from_dict
from explorer.physics.transient.paper import paper_system
from explorer.pipeline import run_pipeline
from explorer.pipeline.datasheets import write_design_datasheet

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "studies" / "paper.toml"

#: a coarse [datasheet] table (the defaults take ~120 simulations)
COARSE = {
    "amplitudes": [5, 90],
    "frequencies": [5, 50, 200, 400],
    "refine": 1,
    "steps": [50, 100],
    "step_repeats": 1,
    "sweep_time": "0.2 s",
    "leakage_positions": [-50, 0, 50],
    "supply_factors": [1.0],
}


def _coarse_study(**ranking):
    data = tomllib.loads(PAPER.read_text())
    data["datasheet"] = dict(COARSE)
    data.pop("optimise", None)
    data.pop("reference_designs", None)
    data["tests"] = {"steps": ["1 mm"], "sines": []}
    data["requirements"] = {"rise_time_ms": "<= 7"}
    data["tuning"] = {"mode": "fixed"}  # the study's gains: tuning (issue 11) costs ~20 s here
    data["ranking"] = {**data.get("ranking", {}), **ranking}
    return study_from_dict(data, str(PAPER), PAPER.parent)


def test_cli_writes_the_contract_files(tmp_path):
    out = tmp_path / "ds"
    cmd = [
        sys.executable,
        "-m",
        "explorer.cli",
        "datasheet",
        str(PAPER),
        "--Ar0",
        "0.1",
        "--d",
        "1",
        "--bender",
        "CMBR08",
        "--out",
        str(out),
        "--amplitudes",
        "5,90",
        "--frequencies",
        "5,50,200,400",
        "--backend",
        "serial",
    ]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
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
    # the gains it was measured with (the paper's study: [tuning] mode = "fixed", no note)
    assert s["controller"]["source"] == "fixed" and s["controller"]["K_p_V_per_mm"] == pytest.approx(9.0)
    assert s["controller"]["note"] is None and "controller (fixed: the study's [controller])" in r.stdout
    # the null leakage after motion, said where
    assert "after the last return to zero" in s["q_null_measured"]
    assert {"omega_n_rad_s", "zeta"} <= set(s["transfer_function"])
    assert s["reference"]["rise_time_ms"] == 7.0 and s["reference"]["pilot_leakage_lpm"] == 0.6
    with open(out / "frequency_response.csv") as f:
        header = next(csv.reader(f))
    assert header[:4] == ["amplitude_pct", "frequency_Hz", "amplitude_ratio_db", "phase_lag_deg"]


def test_cli_bad_amplitude_is_one_line(tmp_path):
    cmd = [
        sys.executable,
        "-m",
        "explorer.cli",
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
        "5,abc",
    ]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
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


def test_serial_and_loky_datasheets_are_identical(tmp_path):
    study = _coarse_study()
    system = paper_system()
    a, _ = write_design_datasheet(study, system, tmp_path / "serial", backend="serial")
    b, _ = write_design_datasheet(study, system, tmp_path / "loky", backend="loky", jobs=2)
    for key in ("tasks", "computed"):
        a.summary.pop(key), b.summary.pop(key)
    assert json.dumps(a.summary, default=str) == json.dumps(b.summary, default=str)
    assert a.frequency_response.equals(b.frequency_response)
    # a second datasheet of the same design comes from the cache
    c, _ = write_design_datasheet(study, system, tmp_path / "serial", backend="serial")
    assert c.summary["computed"] == 0 and c.summary["tasks"] == a.n_simulations


@pytest.mark.slow
def test_run_writes_the_recommended_designs_datasheet(tmp_path):
    study = _coarse_study(top_k=1)
    res = run_pipeline(study, tmp_path / "run", backend="serial", report=False)
    pages = [p for k, p in res.files.items() if k.startswith("datasheet")]
    assert len(pages) == 1 and Path(pages[0]).is_file()
    s = json.loads((Path(pages[0]).parent / "datasheet.json").read_text())
    conf = res.confirmed
    if "recommended" in conf and conf["recommended"].any():
        conf = conf[conf["recommended"]]
    assert s["design"].startswith(f"rank {int(conf['rank'].iloc[0])}:")
