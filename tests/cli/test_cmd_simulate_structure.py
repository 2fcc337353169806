"""simulate --json names the controller structure it simulated with, and a study's
[controller] structure is the one simulated: the paper's 0.7 mm step hunts with the plain
PID (more than 40 um peak to peak on its worst repeat) and holds with conditional integration."""

from __future__ import annotations

import json
from pathlib import Path

from explorer.cli.commands import main

PAPER = Path(__file__).resolve().parents[2] / "studies" / "paper.toml"
ARGS = ["--Ar0", "0.1", "--d", "1", "--bender", "CMBR08", "--step", "0.7", "--json"]


def _run(capsys, study):
    assert main(["simulate", str(study), *ARGS]) == 0
    return json.loads(capsys.readouterr().out)


def test_simulate_json_carries_the_structure(tmp_path, capsys):
    out = _run(capsys, PAPER)
    assert out["controller_structure"] == "pid" and out["hold_ripple_um_worst"] > 40.0
    study = tmp_path / "paper_ci.toml"
    study.write_text(PAPER.read_text() + '\n[controller]\nstructure = "pid+ci"\n')
    out = _run(capsys, study)
    assert out["controller_structure"] == "pid+ci" and out["hold_ripple_um_worst"] < 20.0


def test_a_structure_not_in_the_list_is_refused_in_one_line(tmp_path, capsys):
    study = tmp_path / "bad.toml"
    study.write_text(PAPER.read_text() + '\n[controller]\nstructure = "pd"\n')
    code = main(["simulate", str(study), *ARGS])
    err = capsys.readouterr().err
    assert code != 0 and "structure" in err and "'pid+ci'" in err and "Traceback" not in err
