"""``explorer optimise`` end to end: outputs and JSON, the null state, a bounded answer when no
A_r0 operates, a bad --out."""

from __future__ import annotations

import json

import pytest
from helpers.cli import one_line_user_error, run_explorer
from helpers.paths import PAPER

from explorer import cli
from explorer.inputs.study import load_study


@pytest.mark.slow
def test_cli_writes_outputs_and_json(tmp_path, capsys):
    rc = cli.main(["optimise", str(PAPER), "--out", str(tmp_path), "--json"])
    assert rc == 0
    payload = json.loads(capsys.readouterr().out)
    points = load_study(PAPER).sections["optimise"].points  # the paper study's front grid
    assert set(payload) == {"optimum", "pareto"} and len(payload["pareto"]) == points * 6
    assert payload["optimum"]["bender"] == "CMBR07"
    assert (
        (tmp_path / "pareto.csv")
        .read_text()
        .splitlines()[0]
        .startswith("bender,A_r0_mm2,qvr_max_lpm,d_mm,x0_mm,x_max_mm,stroke_margin_um,force_margin_N,active")
    )
    assert json.loads((tmp_path / "optimum.json").read_text())["why_not_better"]
    rc = cli.main(["optimise", str(tmp_path / "missing.toml")])
    assert rc == 2 and "not found" in capsys.readouterr().err


@pytest.mark.slow
def test_cli_optimum_json_and_pareto_carry_the_null_state(tmp_path, capsys):
    rc = cli.main(["optimise", str(PAPER), "--out", str(tmp_path)])
    assert rc == 0
    assert "floats" in capsys.readouterr().out
    o = json.loads((tmp_path / "optimum.json").read_text())
    assert o["x_null_um"] > 0 and o["q_null_lpm"] > 0.05 and any("floats" in w for w in o["warnings"])
    head = (tmp_path / "pareto.csv").read_text().splitlines()[0].split(",")
    assert "x_null_um" in head and "q_null_lpm" in head


# --- defects 4, 5: the optimiser's searches and its study keys -------------------------------


@pytest.mark.parametrize(
    "key, value",
    [
        ("damping", "10000 N*s/m"),
        ("max_velocity", "1e300 m/s"),
        ("spool_end_area", "1e-9 mm^2"),
    ],
)
def test_optimiser_answers_when_no_A_r0_operates(tmp_path, key, value):
    """Defect 4: with no operating point for any A_r0 the optimiser stepped A_lo ulp by ulp for
    ever (``explorer run`` hung the same way). Now a bounded search and a one-line diagnosis:
    exit status 4 (valid study, no feasible design), under a time limit (SIGALRM)."""
    from helpers.fuzzing import time_limit

    p = tmp_path / "s.toml"
    p.write_text(f'[main_stage]\n{key} = "{value}"\n[optimise]\nobjective = "stroke_margin"\npoints = 5\n')
    with time_limit(120):
        res = run_explorer("optimise", p, "--out", tmp_path / "o")
    assert res.returncode == 4, (res.returncode, res.stderr[-2000:])
    assert "operating point" in res.stdout and "nan" not in res.stdout.split("outputs:")[0]


def test_optimise_out_file(tmp_path):
    """Defect 8: ``optimise --out FILE`` was a FileExistsError traceback."""
    f = tmp_path / "file"
    f.write_text("x")
    p = tmp_path / "s.toml"
    p.write_text("[optimise]\npoints = 3\n")
    one_line_user_error(run_explorer("optimise", p, "--out", f), "--out", "is a file")
