"""The quantities a user gives for one design or one test (the command line's options and the
serve endpoints read the same): ``--Ar0 "0.2 mm^2"``, ``--d 800um``, ``--sine "0.05 kHz"``, or a
bare number in the option's documented unit (``--Ar0 0.2`` is 0.2 mm²).

A bare number more than a factor 10³ outside the plausible range of its quantity in that unit is
refused with the unit it is read in (``--Ar0 2e-7``, SI typed by mistake, would be 2·10⁻⁷ mm²);
a number with a unit is converted (and its dimension checked) by :func:`explorer.core.units.parse_quantity`.
The option's value is the quantity in SI.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from explorer.core.errors import UnitError
from explorer.core.units import parse_quantity

__all__ = ["Quantity", "QUANTITY_OPTIONS", "SLACK", "check_plausible_value"]

#: how far (factor) outside the plausible range a bare number may be before it is refused
SLACK = 1e3

_NUMBER = re.compile(r"^\s*[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?\s*$")


@dataclass(frozen=True)
class Quantity:
    """A quantity option: what it is, the unit of a bare number, its SI unit, and the plausible
    range of a bare number [in ``unit``] (with the reason for it)."""

    what: str
    unit: str  # unit of a bare number, as pint reads it ("mm^2")
    si: str  # SI unit ("m^2")
    low: float  # plausible range, in ``unit``
    high: float
    zero_ok: bool = False
    reason: str = ""

    def parse(self, text: str, option: str) -> float:
        """The option's value in SI; UnitError (one line naming the option, the value and the
        expected unit) when it cannot be read or is implausible."""
        s = str(text).strip()
        if _NUMBER.match(s):
            v = float(s)
            if v == 0 and self.zero_ok:
                return 0.0
            if not v > 0:
                raise UnitError(
                    f"{s}: {self.what} must be > 0" + (" (or 0)" if self.zero_ok else "") + f" [{self.unit}]"
                )
            if not self.low / SLACK <= v <= self.high * SLACK:
                raise UnitError(
                    f"{s}: a bare number is read in {self.unit}, and {s} {self.unit} is not a "
                    f"plausible {self.what} (expected about {self.low:g}-{self.high:g} {self.unit}); "
                    f'write the unit, e.g. {option} "{self.example()}"'
                )
            return parse_quantity(f"{s} {self.unit}", self.si, self.what)
        v = parse_quantity(s, self.si, self.what)
        if not (v > 0 or (self.zero_ok and v == 0)):
            raise UnitError(f"{s}: {self.what} must be > 0" + (" (or 0)" if self.zero_ok else ""))
        return v

    def example(self) -> str:
        return f"{self.low * 10 if self.low * 10 < self.high else self.low:g} {self.unit}"


#: the quantity options of the commands: option -> Quantity. The plausible ranges span the pilot
#: stages this tool sizes (Tamburrano et al. 2020: A_r0 0.05-0.4 mm², d 0.4-1.6 mm, x0 ~0.06 mm,
#: steps and strokes ~1 mm, sines 50-100 Hz) with a decade or more either side.
QUANTITY_OPTIONS = {
    "--Ar0": Quantity("fixed-orifice area A_r0", "mm^2", "m^2", 1e-3, 10.0),
    "--d": Quantity("nozzle diameter d", "mm", "m", 0.05, 10.0),
    "--x0": Quantity("pre-compression x0", "mm", "m", 1e-3, 1.0, zero_ok=True),
    "--step": Quantity("step demand", "mm", "m", 1e-3, 20.0),
    "--amplitude": Quantity("sine amplitude", "mm", "m", 1e-3, 20.0),
    "--sine": Quantity("sine frequency", "Hz", "Hz", 0.1, 5000.0),
}


def check_plausible_value(option: str, v: float | None) -> None:
    """UnitError (one line: the option, its value in the option's unit, the plausible range) for
    an SI value ``v`` of ``option`` outside its plausible range, whatever unit it was given in."""
    q = QUANTITY_OPTIONS.get(option)
    if v is None or q is None or (v == 0 and q.zero_ok):
        return
    x = v / parse_quantity(f"1 {q.unit}", q.si)
    if not q.low / SLACK <= x <= q.high * SLACK:
        raise UnitError(
            f"{option} = {x:.3g} {q.unit} is not a plausible {q.what}: expected about "
            f"{q.low:g}-{q.high:g} {q.unit} (a factor {SLACK:g} beyond is accepted)"
        )
