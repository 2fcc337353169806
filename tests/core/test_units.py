"""The one unit parser (explorer.core.units): the bounded grammar reads every unit the tool
uses and refuses everything outside it with one UnitError naming the field and the value."""

from __future__ import annotations

import subprocess
import sys

import pytest

from explorer.core.errors import UnitError
from explorer.core.units import parse_quantity

# --- defect 1: unit expressions -------------------------------------------------------------


@pytest.mark.parametrize(
    "text, si, fragment",
    [
        ("7 mm / 0", "m", "'0' where a unit name was expected"),  # was ZeroDivisionError
        ("(7 mm", "m", "expected a number and a unit"),  # was tokenize.TokenError
        ("7 (mm", "m", "without its ')'"),
        ("10**400 mm", "m", "where a unit name was expected"),  # was OverflowError
        ("9**9**9 g", "kg", "where a unit name was expected"),  # hung past 60 s
        ("7 mm^2^3", "m^6", "a power of a power"),
        ("7 mm^99", "m", "power 99 (at most 9)"),
        ("7 ((((mm))))", "m", "nested parentheses"),
        ("1e400 mm", "m", "must be finite"),
        ("nan mm", "m", "must be finite"),
        ("-inf bar", "Pa", "must be finite"),
        ("1e300 km^3", "m^3", "must be finite"),  # finite number, infinite SI value
        ("7 furlongs_of_x", "m", "unknown unit"),
        ("7 mm.real", "m", "'.' in the unit"),
        ("7 __import__('os')", "m", "where a unit name was expected"),
        ("x" * 500, "m", "at most 100 characters"),
    ],
)
def test_unit_strings_outside_the_grammar_are_unit_errors(text, si, fragment):
    """Defect 1: pint's own exceptions (ZeroDivisionError, TokenError, OverflowError) and the
    exponent tower that hung become one UnitError naming the field, the value and the grammar."""
    with pytest.raises(UnitError) as exc:
        parse_quantity(text, si, "s.toml [main_stage].mass")
    msg = str(exc.value)
    assert msg.startswith("s.toml [main_stage].mass: ") and fragment in msg, msg
    assert len(msg) < 400 and "\n" not in msg


@pytest.mark.parametrize("value", [float("nan"), float("inf"), -float("inf"), 10**400])
def test_non_finite_numbers_must_be_finite(value):
    """Defect 1/15: nan, inf and a float overflow say "must be finite"."""
    with pytest.raises(UnitError, match="must be finite"):
        parse_quantity(value, "", "[oil].air_fraction")


@pytest.mark.parametrize(
    "text, si, expected",
    [
        ("7 mm", "m", 7e-3),
        ("7mm", "m", 7e-3),
        ("0.34 N/um", "N/m", 0.34e6),
        ("450 V/(mm*s)", "V/(m*s)", 450e3),
        ("7500 1/s", "1/s", 7500.0),
        ("10 N s/m", "N*s/m", 10.0),
        ("1.2 L/min", "m^3/s", 1.2e-3 / 60),
        ("3 µm", "m", 3e-6),
        ("3 μm", "m", 3e-6),
        ("0.1 mm**2", "m^2", 1e-7),
        ("1e-06 m^2", "m^2", 1e-6),
        ("851 kg/m^3", "kg/m^3", 851.0),
        ("50 %", "", 0.5),
        ("0.7", "", 0.7),
        ("2 m^-1", "1/m", 2.0),
        ("-1 um", "m", -1e-6),
    ],
)
def test_the_grammar_reads_every_unit_the_tool_uses(text, si, expected):
    """The bounded grammar still reads the units of the studies, the README and the resolved
    study.json (independent values: SI by hand)."""
    assert parse_quantity(text, si) == pytest.approx(expected, rel=1e-12)


def test_exponent_tower_does_not_hang(tmp_path):
    """Defect 1: ``mass = "9**9**9 g"`` is refused at once (it hung past 60 s): in a subprocess
    with a hard time limit so a regression cannot hang the suite."""
    p = tmp_path / "s.toml"
    p.write_text('[main_stage]\nmass = "9**9**9 g"\n')
    code = (
        "import sys, explorer\n"
        "try:\n    explorer.load_study(sys.argv[1])\n"
        "except explorer.UnitError as e:\n    print(e)\n"
    )
    out = subprocess.run([sys.executable, "-c", code, str(p)], capture_output=True, text=True, timeout=60)
    assert "[main_stage].mass" in out.stdout and out.returncode == 0, out.stderr
