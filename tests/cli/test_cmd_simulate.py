"""``explorer simulate`` end to end: the JSON contract, sines, bad arguments, the study's sine
amplitude, which gains it used, --tune."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from helpers.cli import cli_json, run_cli, run_explorer
from helpers.paths import PAPER, ROOT

#: the paper's design on the command line
PAPER_DESIGN = ("--Ar0", "0.1", "--d", "1.0", "--bender", "CMBR08")


def test_cli_simulate_json_contract(tmp_path):
    plot = tmp_path / "step.html"
    r = run_cli("simulate", PAPER, *PAPER_DESIGN, "--step", "1", "--json", "--plot", plot, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    for key in [
        "rise_time_ms",
        "overshoot_pct",
        "settling_time_ms",
        "x_open_max_mm",
        "v_max_mps",
        "qv_max_lpm",
        "q_null_lpm",
        "Q_setpoint_lpm",
        "success",
        "message",
    ]:
        assert key in out
    assert out["success"] is True
    # docs/model.md: at the 1 mm step the largest opening and velocity come close to x_max and v_max
    assert out["x_open_max_mm"] == pytest.approx(0.05406, rel=0.15)
    assert out["v_max_mps"] == pytest.approx(0.25, rel=0.15)
    html = plot.read_text()
    assert "<script src=" not in html and "Plotly.newPlot" in html  # self-contained


def test_cli_simulate_sine_and_errors(tmp_path):
    r = run_cli("simulate", PAPER, *PAPER_DESIGN, "--sine", "50", "--json", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["success"] and 0 < out["phase_lag_deg"] < 90 and out["amplitude_ratio_db"] < 0
    no_operating_point = ("--Ar0", "0.03", "--d", "1.0", "--bender", "CMBR08")
    r = run_cli("simulate", PAPER, *no_operating_point, "--step", "1", cwd=tmp_path)
    assert r.returncode == 2 and "no operating point" in r.stderr and "Traceback" not in r.stderr


# --- defects 8, 9, 14: simulate's arguments, output grids -------------------------------------

SIM = ["simulate", PAPER, "--Ar0", "0.1", "--d", "1.0", "--bender", "CMBR08"]


@pytest.mark.parametrize(
    "args, fragment",
    [
        (["--sine", "nan"], "must be finite"),  # was ValueError
        (["--sine", "inf"], "must be finite"),  # was ZeroDivisionError
        (["--sine", "1e-6 Hz"], "plausible"),  # tried to allocate 3.6 TiB
        (["--sine", "0.01"], "GiB"),  # 7.5 GiB
        (["--sine", "0.01 Hz"], "set the study's [solver] output_step between"),  # no option of the command
        (["--sine", "0.05"], "the command line has no option for it), or give a higher --sine"),
        (["--sine", "1e9 Hz"], "plausible"),  # "succeeded" with +10.9 dB
        (["--step", "1", "--Ar0", "1e300 mm^2"], "plausible"),  # was ZeroDivisionError
        (["--sine", "50", "--amplitude", "1e-300 mm"], "plausible"),  # reported 5644 dB
        (["--step", "0.5", "--d", "1e-300 mm"], "plausible"),  # an opening of 3e293 mm
        (["--step", "0.5", "--plot", "."], "is a directory"),  # was IsADirectoryError
        (["--step", "0.5", "--plot", "/proc/x.html"], "--plot"),
    ],
)
def test_simulate_arguments(tmp_path, args, fragment):
    """Defects 8 and 9: each bad simulate argument is one line and exit status 2."""
    res = run_explorer(*SIM, *args, cwd=tmp_path, timeout=120)
    assert res.returncode == 2, (res.returncode, res.stderr[-2000:])
    assert "Traceback" not in res.stderr and fragment in res.stderr, res.stderr


def test_simulate_sine_takes_the_study_amplitude_unless_given(tmp_path, monkeypatch, capsys):
    """Item 2: no hidden 1 mm: the study's [tests] sine_amplitude, or --amplitude (with units)."""
    import re

    import explorer.physics.transient as sim  # the record explorer simulate prints runs it

    text = (ROOT / "studies" / "paper.toml").read_text(encoding="utf-8")
    text, n = re.subn(r"(?m)^sine_amplitude = .*$", 'sine_amplitude = "0.4 mm"', text)
    assert n == 1
    study = tmp_path / "s.toml"
    study.write_text(text, encoding="utf-8")
    import tomllib

    assert tomllib.loads(text)["tests"]["sine_amplitude"] == "0.4 mm"
    seen = []
    real = sim.simulate
    monkeypatch.setattr(sim, "simulate", lambda system, test: seen.append(test) or real(system, test))
    base = ["simulate", str(study), "--Ar0", "0.1", "--d", "1", "--bender", "CMBR08", "--json"]
    cli_json(capsys, base + ["--sine", "50"])
    cli_json(capsys, base + ["--sine", "0.05 kHz", "--amplitude", "300um"])
    assert seen[0].amplitude == pytest.approx(0.4e-3) and seen[0].frequency == pytest.approx(50)
    assert seen[1].amplitude == pytest.approx(0.3e-3) and seen[1].frequency == pytest.approx(50)


# ---- which controller simulate, compare --simulate and datasheet used --------------------------------


def _auto_tuning_study(tmp_path, tuning: str = "") -> Path:
    """The paper's study with [tuning] mode = "auto" (the default of a study without [tuning]): explorer
    run tunes each design, and one 1 mm step as its only step test."""
    text = (ROOT / "studies" / "paper.toml").read_text(encoding="utf-8")
    text = text.replace('[tuning]\nmode = "fixed"', '[tuning]\nmode = "auto"\n' + tuning)
    text = text.replace('steps = ["0.3 mm", "0.5 mm", "0.7 mm", "1 mm"]', 'steps = ["1 mm"]')
    assert 'mode = "auto"' in text and 'steps = ["1 mm"]' in text
    p = tmp_path / "auto.toml"
    p.write_text(text, encoding="utf-8")
    return p


def test_simulate_and_compare_say_which_gains_they_used(tmp_path, capsys):
    """With [tuning] mode = "auto" explorer run tunes each design, but simulate and compare
    --simulate ran the study's fixed [controller] gains without a word (a design "never reached"
    in simulate and passed in run). Now they print the gains and a note, also in --json."""
    from explorer.cli.commands import main

    study = _auto_tuning_study(tmp_path)
    sim = ["simulate", str(study), "--Ar0", "0.1", "--d", "1", "--bender", "CMBR08", "--step", "1"]
    out = cli_json(capsys, [*sim, "--json"])
    assert out["controller"]["source"] == "fixed" and out["controller"]["K_p_V_per_mm"] == pytest.approx(9.0)
    assert "--tune" in out["controller_note"] and "[controller]" in out["controller_note"]
    assert main(sim) == 0
    text = capsys.readouterr().out
    assert (
        "controller (fixed: the study's [controller]): K_p 9 V/mm" in text and "note: [tuning] mode" in text
    )
    rows = cli_json(
        capsys,
        [
            "compare",
            str(study),
            "--design",
            "p: A_r0=0.1 mm^2, d=1 mm, bender=CMBR08",
            "--simulate",
            "--json",
        ],
    )
    assert rows[0]["controller"]["source"] == "fixed" and "explorer.tune" in rows[0]["controller_note"]
    # a study that fixes its gains ([tuning] mode = "fixed"): no note
    fixed = tmp_path / "fixed.toml"
    fixed.write_text(PAPER.read_text().replace('[tuning]\nmode = "auto"', '[tuning]\nmode = "fixed"'))
    assert 'mode = "fixed"' in fixed.read_text()
    out = cli_json(
        capsys,
        ["simulate", str(fixed), "--Ar0", "0.1", "--d", "1", "--bender", "CMBR08", "--step", "1", "--json"],
    )
    assert out["controller"]["source"] == "fixed" and out["controller_note"] is None


def test_simulate_tune_uses_the_gains_explorer_tune_finds(tmp_path, capsys):
    """--tune: the design's PID tuned as explorer run tunes it (explorer.tune, the study's
    [tuning]; a small budget here)."""
    import explorer

    study = _auto_tuning_study(tmp_path, "max_simulations = 16\nscan = 4\n")
    out = cli_json(
        capsys,
        [
            "simulate",
            str(study),
            "--Ar0",
            "0.1",
            "--d",
            "1",
            "--bender",
            "CMBR08",
            "--step",
            "1",
            "--tune",
            "--json",
        ],
    )
    assert out["controller"]["source"] == "tuned" and out["controller_note"] is None
    tuned = explorer.tune(explorer.load_study(study), {"A_r0": "0.1 mm^2", "d": "1 mm", "bender": "CMBR08"})
    auto = tuned[tuned["controller"] == "auto"].iloc[0]
    for key in ("K_p_V_per_mm", "K_I_V_per_mm_s", "K_D_V_s_per_mm", "filter_coefficient_per_s"):
        assert out["controller"][key] == pytest.approx(auto[key], rel=1e-9)
    assert out["controller"]["anti_windup"] == auto["anti_windup"]
