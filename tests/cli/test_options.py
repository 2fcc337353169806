"""Numeric options that take quantities (explorer.cli.options): units, implausible bare numbers,
wrong dimensions."""

from __future__ import annotations

import pytest
from helpers.cli import cli_json
from helpers.paths import ROOT

# ---- items 2, 3: the command line takes quantities; simulate --sine takes the study's amplitude --

PAPER = str(ROOT / "studies" / "paper.toml")


def test_cli_options_take_quantities_with_units(capsys):
    """Item 3: --Ar0 "0.2 mm^2" and --d 800um are the bare 0.2 and 0.8 (the documented mm², mm)."""
    base = ["evaluate", PAPER, "--bender", "CMBR08", "--json"]
    with_units = cli_json(capsys, base + ["--Ar0", "0.2 mm^2", "--d", "800um", "--x0", "40 um"])
    bare = cli_json(capsys, base + ["--Ar0", "0.2", "--d", "0.8", "--x0", "0.04"])
    assert with_units.keys() == bare.keys()
    for k, v in bare.items():
        assert with_units[k] == (pytest.approx(v, rel=1e-9) if isinstance(v, float) else v), k
    assert with_units["A_r0_mm2"] == pytest.approx(0.2) and with_units["d_mm"] == pytest.approx(0.8)
    assert with_units["x0_mm"] == pytest.approx(0.04)
    si = cli_json(capsys, base + ["--Ar0", "2e-7 m^2", "--d", "0.001 m"])
    assert si["A_r0_mm2"] == pytest.approx(0.2) and si["d_mm"] == pytest.approx(1.0)


@pytest.mark.parametrize(
    "option, value, unit", [("--Ar0", "2e-7", "mm^2"), ("--d", "1e-5", "mm"), ("--Ar0", "5e5", "mm^2")]
)
def test_cli_refuses_an_implausible_bare_number_naming_the_unit(capsys, option, value, unit):
    """Item 3: SI typed by mistake (2e-7 for mm²) is an error (status 2) naming the expected unit."""
    from explorer.cli.commands import main

    argv = ["evaluate", PAPER, "--Ar0", "0.1", "--d", "1", "--bender", "CMBR08"]
    argv[argv.index(option) + 1] = value
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert f"read in {unit}" in err and option in err and "Traceback" not in err


def test_cli_refuses_a_quantity_of_the_wrong_dimension(capsys):
    from explorer.cli.commands import main

    with pytest.raises(SystemExit) as exc:
        main(["evaluate", PAPER, "--Ar0", "0.2 mm", "--d", "1", "--bender", "CMBR08"])
    assert exc.value.code == 2 and "dimension" in capsys.readouterr().err
