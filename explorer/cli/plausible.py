"""Quantity options given with a unit are held to the same plausible range as bare numbers.

:mod:`explorer.cli.options` refuses a bare number far outside its quantity's plausible range
(``--d 1e-300``); a value written with its unit (``--d "1e-300 mm"``) was taken as it stood and
gave nonsense (an opening of 3·10²⁹³ mm, 5644 dB for ``--amplitude "1e-300 mm"``) or a
ZeroDivisionError (``--Ar0 "1e300 mm^2"``). :func:`check_plausible` applies the option's range,
with the same factor :data:`explorer.core.quantities.SLACK` either side, whatever the unit.
"""

from __future__ import annotations

from explorer.core.quantities import check_plausible_value

__all__ = ["check_plausible", "OPTION_ATTRS"]

#: option -> argparse attribute
OPTION_ATTRS = {
    "--Ar0": "Ar0",
    "--d": "d",
    "--x0": "x0",
    "--step": "step",
    "--amplitude": "amplitude",
    "--sine": "sine",
}


def check_plausible(args, options=tuple(OPTION_ATTRS)) -> None:
    """UnitError (one line: the option, its value in the option's unit, the plausible range)
    for a quantity option of ``args`` outside its plausible range."""
    for opt in options:
        check_plausible_value(opt, getattr(args, OPTION_ATTRS[opt], None))
