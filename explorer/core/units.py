"""The one place that converts units, and the nomenclature of the public tables.

Inside the package everything is SI. Study files give quantities as strings with a unit
(``"7 mm"``, ``"210 bar"``, ``"0.1 mm^2"``), parsed with pint and checked for dimension;
tables, JSON and plots speak engineering units (mm, µm, mm², bar, L/min) and every public
column carries its unit as a suffix (``x_max_mm``).

The flattening rule from the paper's symbols to names: subscripts joined with ``_``
(``A_{r0}`` -> ``A_r0``, ``(q_{v,r})_{max}`` -> ``qvr_max``, ``F_{b,max}`` -> ``F_b_max``),
then the display unit appended: ``_mm``, ``_um``, ``_mm2``, ``_bar``, ``_lpm``, ``_N``, ``_mps``.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from functools import lru_cache

from explorer.core.errors import UnitError

__all__ = [
    "DISPLAY_FACTOR",
    "NOMENCLATURE",
    "Term",
    "parse_quantity",
    "to_display",
    "column",
    "format_quantity",
]

#: multiply an SI value by this to get the display unit (suffix -> factor)
DISPLAY_FACTOR: dict[str, float] = {
    "mm": 1e3,  # m -> mm
    "um": 1e6,  # m -> µm
    "mm2": 1e6,  # m^2 -> mm^2
    "mm3": 1e9,  # m^3 -> mm^3
    "bar": 1e-5,  # Pa -> bar
    "lpm": 6e4,  # m^3/s -> L/min
    "N": 1.0,
    "mps": 1.0,  # m/s
    "ms": 1e3,  # s -> ms
    "deg": 180.0 / math.pi,
    "Npum": 1e-6,  # N/m -> N/µm
    "": 1.0,
}

#: label of each display suffix, for plot axes
DISPLAY_LABEL: dict[str, str] = {
    "mm": "mm",
    "um": "µm",
    "mm2": "mm²",
    "mm3": "mm³",
    "bar": "bar",
    "lpm": "L/min",
    "N": "N",
    "mps": "m/s",
    "ms": "ms",
    "deg": "deg",
    "Npum": "N/µm",
    "": "",
}


@dataclass(frozen=True)
class Term:
    """One row of the nomenclature: a quantity of the public tables."""

    name: str
    meaning: str
    si_unit: str
    display: str
    equation: str = ""

    @property
    def column(self) -> str:
        return f"{self.name}_{self.display}" if self.display else self.name

    @property
    def label(self) -> str:
        unit = DISPLAY_LABEL[self.display]
        return f"{self.meaning} [{unit}]" if unit else self.meaning


_TERMS = [
    Term("A_r0", "fixed-orifice area A_r0", "m^2", "mm2", "(11), (28)"),
    Term("d", "nozzle diameter d", "m", "mm", "(15)"),
    Term("x0", "pre-compression x0", "m", "mm", "(17), (34)"),
    Term("x0_failsafe", "fail-safe pre-compression", "m", "mm", "(34)"),
    Term("x_max", "largest piezo-valve opening x_max", "m", "mm", "(29)"),
    Term("p_l", "left pilot pressure p_l", "Pa", "bar", "(28)"),
    Term("p_r", "right pilot pressure p_r", "Pa", "bar", "(27)"),
    Term("qvr_max", "largest piezo-valve flow (q_v,r)max", "m^3/s", "lpm", "(30)"),
    Term("F_flow0", "flow force on the closed valve", "N", "N", "(18) at x = 0"),
    Term("stroke_margin", "stroke margin L_max - x_max - x0", "m", "um", "(31)"),
    Term("force_margin", "force margin F_b,max + k_rb x0 - F_flow0", "N", "N", "(32)"),
    Term("meter_ratio", "nozzle-to-gap area ratio (pi d^2/4)/(pi d x_max)", "", "", "(33)"),
    Term("q_null", "piezo leakage at null, per valve", "m^3/s", "lpm", "(11), (14), (16)"),
    Term("Q_max", "main flow at X_max", "m^3/s", "lpm", "(5)"),
    Term("L_max", "free stroke L_max", "m", "um", "Table 1"),
    Term("F_b_max", "blocking force F_b,max", "N", "N", "Table 1"),
    Term("k_rb", "bender stiffness k_rb", "N/m", "Npum", "Table 1"),
]

#: name -> Term
NOMENCLATURE: dict[str, Term] = {t.name: t for t in _TERMS}


def column(name: str) -> str:
    """Public column name of quantity ``name`` (``"x_max"`` -> ``"x_max_mm"``)."""
    return NOMENCLATURE[name].column


def to_display(name: str, value):
    """SI value of quantity ``name`` in its display unit."""
    return value * DISPLAY_FACTOR[NOMENCLATURE[name].display]


@lru_cache(maxsize=1)
def _registry():
    import pint  # deferred: building the registry takes about 0.3 s, only studies need it

    ureg = pint.UnitRegistry()
    return ureg


#: bounds of the quantity grammar: a study value is short; a unit never needs more than a few
#: nested parentheses or a power above 9 (m^3, 1/s^2 are the largest in this tool)
MAX_QUANTITY_CHARS = 100
MAX_PAREN_DEPTH = 3
MAX_POWER = 9

_NUMBER = re.compile(r"[-+]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][-+]?\d{1,4})?")
_NOT_FINITE = re.compile(r"[-+]?(?:nan|inf|infinity)\b", re.IGNORECASE)
_POWER = re.compile(r"(?:\^|\*\*)\s*([-+]?\d+(?:\.\d+)?)")
_GRAMMAR = (
    'a number and a unit such as "7 mm", "0.1 mm^2", "10 N*s/m", "450 V/(mm*s)", "7500 1/s" '
    f"(unit names, * and /, parentheses {MAX_PAREN_DEPTH} deep, powers up to {MAX_POWER})"
)


def _is_name_char(ch: str, first: bool) -> bool:
    if ch.isalpha() or ch in "_°%":
        return True
    return not first and ch.isdigit()


def _check_unit(expr: str) -> str | None:
    """Why ``expr`` is not a unit expression of the bounded grammar, or None if it is one.

    Grammar (whitespace between tokens allowed; adjacent names multiply)::

        expr  := term ((* | / | whitespace) term)*
        term  := (name | 1 | "(" expr ")") [(^ | **) power]
        power := optional sign, digits (|power| <= MAX_POWER)

    There are no numbers but ``1`` and bounded powers, and the nesting depth is bounded, so
    pint evaluates at most ``MAX_QUANTITY_CHARS`` symbols, each a registry lookup.
    """
    i, n, depth = 0, len(expr), 0
    expect_term = True
    while i < n:
        ch = expr[i]
        if ch.isspace():
            i += 1
            continue
        if expect_term:
            if ch == "(":
                depth += 1
                if depth > MAX_PAREN_DEPTH:
                    return f"more than {MAX_PAREN_DEPTH} nested parentheses"
                i += 1
                continue
            if ch == "1" and (i + 1 == n or not expr[i + 1].isdigit()):
                i += 1
            elif _is_name_char(ch, True):
                while i < n and _is_name_char(expr[i], False):
                    i += 1
            else:
                return f"{ch!r} where a unit name was expected"
            expect_term = False
        elif ch == ")":
            depth -= 1
            if depth < 0:
                return "a ')' without its '('"
            i += 1
        elif (m := _POWER.match(expr, i)) is not None:
            if abs(float(m.group(1))) > MAX_POWER:
                return f"power {m.group(1)} (at most {MAX_POWER})"
            i = m.end()
            nxt = expr[i:].lstrip()[:1]
            if nxt == "^" or nxt == "*" and expr[i:].lstrip()[:2] == "**":
                return "a power of a power"
        elif ch in "*/":
            i += 1
            expect_term = True
        elif _is_name_char(ch, True) or ch == "(" or ch == "1":
            expect_term = True  # implicit multiplication: "N s/m"
        else:
            return f"{ch!r} in the unit"
    if expect_term:
        return "a unit expression that ends with an operator"
    if depth:
        return "a '(' without its ')'"
    return None


#: pint-free fast path for the common units (start-up time: pint's import and registry cost
#: about 0.3 s): unit as written -> (factor to SI, SI unit). A value of a unit not listed here,
#: or for a field whose SI unit is not one of these, goes through pint.
_FAST_UNITS: dict[str, tuple[float, str]] = {
    "m": (1.0, "m"),
    "cm": (1e-2, "m"),
    "mm": (1e-3, "m"),
    "um": (1e-6, "m"),
    "µm": (1e-6, "m"),
    "μm": (1e-6, "m"),
    "nm": (1e-9, "m"),
    "m^2": (1.0, "m^2"),
    "m**2": (1.0, "m^2"),
    "cm^2": (1e-4, "m^2"),
    "mm^2": (1e-6, "m^2"),
    "mm**2": (1e-6, "m^2"),
    "um^2": (1e-12, "m^2"),
    "m^3": (1.0, "m^3"),
    "cm^3": (1e-6, "m^3"),
    "mm^3": (1e-9, "m^3"),
    "Pa": (1.0, "Pa"),
    "kPa": (1e3, "Pa"),
    "MPa": (1e6, "Pa"),
    "GPa": (1e9, "Pa"),
    "bar": (1e5, "Pa"),
    "mbar": (1e2, "Pa"),
    "s": (1.0, "s"),
    "ms": (1e-3, "s"),
    "us": (1e-6, "s"),
    "µs": (1e-6, "s"),
    "Hz": (1.0, "Hz"),
    "kHz": (1e3, "Hz"),
    "1/s": (1.0, "1/s"),
    "kg": (1.0, "kg"),
    "g": (1e-3, "kg"),
    "mg": (1e-6, "kg"),
    "N": (1.0, "N"),
    "mN": (1e-3, "N"),
    "kN": (1e3, "N"),
    "N/m": (1.0, "N/m"),
    "N/mm": (1e3, "N/m"),
    "N/um": (1e6, "N/m"),
    "N/µm": (1e6, "N/m"),
    "N*s/m": (1.0, "N*s/m"),
    "m/s": (1.0, "m/s"),
    "mm/s": (1e-3, "m/s"),
    "kg/m^3": (1.0, "kg/m^3"),
    "m^3/s": (1.0, "m^3/s"),
    "L/min": (1e-3 / 60.0, "m^3/s"),
    "l/min": (1e-3 / 60.0, "m^3/s"),
    "rad": (1.0, "rad"),
    "deg": (math.pi / 180.0, "rad"),
    "rad/s": (1.0, "rad/s"),
    "V": (1.0, "V"),
    "V/m": (1.0, "V/m"),
    "V/mm": (1e3, "V/m"),
    "A": (1.0, "A"),
    "mA": (1e-3, "A"),
    "F": (1.0, "F"),
    "uF": (1e-6, "F"),
    "µF": (1e-6, "F"),
    "nF": (1e-9, "F"),
}
#: SI units that name the same dimension in pint (Hz = 1/s; rad is dimensionless there)
_SAME_SI = {"Hz": "1/s", "rad/s": "1/s"}


def _fast(magnitude: float, expr: str, si_unit: str) -> float | None:
    """SI value of ``magnitude expr`` from the table, or None when pint must answer."""
    hit = _FAST_UNITS.get(expr.replace(" ", ""))
    if hit is None:
        return None
    factor, si = hit
    if si == si_unit or _SAME_SI.get(si, si) == _SAME_SI.get(si_unit, si_unit) != "rad":
        return magnitude * factor
    return None


def _short(text: str, limit: int = 40) -> str:
    """``text`` quoted for a message, cut to ``limit`` characters."""
    return repr(text) if len(text) <= limit else repr(text[:limit]) + f"... ({len(text)} characters)"


@lru_cache(maxsize=4096)
def _parse(text: str, si_unit: str) -> float:
    """SI value of the quantity string ``text`` (bounded grammar; the common units from a table,
    the others by pint)."""
    if len(text) > MAX_QUANTITY_CHARS:
        raise UnitError(
            f"{_short(text)} is too long for a quantity (at most {MAX_QUANTITY_CHARS} characters)"
        )
    if _NOT_FINITE.match(text):
        raise UnitError(f"{text!r}: the number must be finite")
    m = _NUMBER.match(text)
    if m is None:
        raise UnitError(f"cannot read {text!r} as a quantity: expected {_GRAMMAR}")
    magnitude = float(m.group(0))
    if not math.isfinite(magnitude):
        raise UnitError(f"{text!r}: the number must be finite (at most about 1.8e308)")
    expr = text[m.end() :].strip()
    if expr:
        why = _check_unit(expr)
        if why is not None:
            raise UnitError(f"cannot read {text!r} as a quantity ({why}): expected {_GRAMMAR}")
    if not expr and not si_unit:
        return magnitude
    if expr and (value := _fast(magnitude, expr, si_unit)) is not None:
        if not math.isfinite(value):
            raise UnitError(f"{text!r} is {value} in {si_unit}: the value must be finite")
        return value
    import pint  # deferred: only a unit outside the fast table needs pint (0.3 s to import)

    ureg = _registry()
    try:
        q = ureg.Quantity(magnitude, expr) if expr else ureg.Quantity(magnitude)
        target = ureg.Quantity(1.0, si_unit) if si_unit else ureg.Quantity(1.0)
        if q.dimensionality != target.dimensionality:
            want = (
                f"a quantity in {si_unit} or any unit of the same dimension" if si_unit else "a plain number"
            )
            raise UnitError(f"{text!r} has dimension {q.dimensionality}; expected {want}")
        value = float(q.to(target.units).magnitude)
    except UnitError:
        raise
    except pint.errors.UndefinedUnitError as exc:
        raise UnitError(f"cannot read {text!r} as a quantity: unknown unit ({exc})") from None
    except Exception as exc:  # noqa: BLE001 - pint's parser raises many types (tokenize, offset
        # units, arithmetic); on input the grammar has bounded, each one means "not a unit"
        raise UnitError(
            f"cannot read {text!r} as a quantity ({type(exc).__name__}: {exc}); expected {_GRAMMAR}"
        ) from None
    if not math.isfinite(value):
        raise UnitError(f"{text!r} is {value} in {si_unit or 'SI'}: the value must be finite")
    return value


def parse_quantity(value, si_unit: str, where: str = "") -> float:
    """Read ``value`` (a string with a unit, or a number for a dimensionless field) in SI.

    Parameters
    ----------
    value : str or float
        ``"7 mm"``, ``"210 bar"``, ``"0.34 N/um"``; a bare number only where ``si_unit`` is ``""``.
        Strings follow a bounded grammar: a number, then a unit expression of names, ``*``,
        ``/``, parentheses and small integer powers (see :func:`_check_unit`).
    si_unit : str
        SI unit the result is expressed in (pint spelling), ``""`` for dimensionless.
    where : str
        Location for error messages (``"studies/x.toml [main_stage].spool_diameter"``).

    Raises
    ------
    UnitError
        No unit, unknown unit, wrong dimension, a string outside the grammar or a value that
        is not finite; the message names ``where`` and the value and says what is allowed.
    """
    prefix = f"{where}: " if where else ""
    if isinstance(value, bool):
        raise UnitError(f"{prefix}{value!r} is not a quantity")
    if isinstance(value, (int, float)):
        if isinstance(value, float) and not math.isfinite(value) or abs(value) > 1e308:
            raise UnitError(f"{prefix}{_short(repr(value))}: the value must be finite")
        if si_unit:
            raise UnitError(f'{prefix}{value!r} has no unit; write it with one, e.g. "{value} {si_unit}"')
        result = float(value)
    elif isinstance(value, str):
        try:
            result = _parse(value.strip(), si_unit)
        except UnitError as exc:
            raise UnitError(f"{prefix}{exc}") from None
    else:
        raise UnitError(f'{prefix}{_short(repr(value))} is not a quantity; write a string such as "7 mm"')
    if not math.isfinite(result):
        raise UnitError(f"{prefix}{value!r}: the value must be finite")
    return result


def format_quantity(value: float, si_unit: str) -> str:
    """An SI value as a string the study loader reads back (``"0.007 m"``)."""
    return f"{value!r} {si_unit}".strip()
