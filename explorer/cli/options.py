"""Numeric command-line options that take quantities: ``--Ar0 "0.2 mm^2"``, ``--d 800um``,
``--sine "0.05 kHz"``, or a bare number in the option's documented unit (``--Ar0 0.2`` is 0.2 mm²).
The quantities, their units and plausible ranges are :mod:`explorer.core.quantities` (the serve
endpoints read the same); the option's value is the quantity in SI.
"""

from __future__ import annotations

import argparse

from explorer.core.errors import UnitError
from explorer.core.quantities import QUANTITY_OPTIONS, SLACK, Quantity

__all__ = ["Quantity", "QUANTITY_OPTIONS", "quantity_type", "SLACK"]


def quantity_type(option: str, quantity: Quantity | None = None):
    """An argparse ``type=`` for ``option``: the value in SI (argparse reports a bad value as
    ``argument OPTION: ...`` and exits with status 2)."""
    q = quantity or QUANTITY_OPTIONS[option]

    def convert(text: str) -> float:
        try:
            return q.parse(text, option)
        except UnitError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    convert.__name__ = f"quantity in {q.unit}"  # argparse names the type in its messages
    return convert
