"""``explorer compare`` end to end: side by side, and the study's reference designs."""

from __future__ import annotations

import pytest
from helpers.cli import cli_json
from helpers.paths import ROOT

# ---- items 2, 3: the command line takes quantities; simulate --sine takes the study's amplitude --

PAPER = str(ROOT / "studies" / "paper.toml")


# ---- item 10: explorer compare on the command line --------------------------------------------------


def test_compare_command_side_by_side_and_reference_designs(tmp_path, capsys):

    from explorer.cli.commands import main

    assert (
        main(
            [
                "compare",
                PAPER,
                "--design",
                "paper: A_r0=0.1 mm^2, d=1 mm, bender=CMBR08",
                "--design",
                "mine: A_r0=0.0875, d=0.8, bender=CMBR08",
            ]
        )
        == 0
    )
    out = capsys.readouterr().out.splitlines()
    header = next(ln for ln in out if "paper" in ln and "mine" in ln)
    assert header.split() == ["paper", "mine"]
    x_max = next(ln for ln in out if ln.startswith("x_max_mm")).split()
    assert float(x_max[1]) == pytest.approx(0.05406, abs=5e-5)  # Table 3
    # the study's [[reference_designs]] when no --design is given
    text = (ROOT / "studies" / "paper.toml").read_text(encoding="utf-8")
    if "[[reference_designs]]" not in text:
        text += '\n[[reference_designs]]\nname = "paper"\nA_r0 = "0.1 mm^2"\nd = "1 mm"\nbender = "CMBR08"\n'
    study = tmp_path / "s.toml"
    study.write_text(text, encoding="utf-8")
    rows = cli_json(capsys, ["compare", str(study), "--json"])
    assert "paper" in [r["name"] for r in rows]
    paper = next(r for r in rows if r["name"] == "paper")
    assert paper["x_max_mm"] == pytest.approx(0.05406, abs=5e-6)
    no_refs = tmp_path / "n.toml"
    no_refs.write_text(text.split("[[reference_designs]]")[0], encoding="utf-8")
    assert main(["compare", str(no_refs)]) == 2
    assert "--design" in capsys.readouterr().err
