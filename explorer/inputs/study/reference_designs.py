"""Section ``[[reference_designs]]``: named designs evaluated, confirmed with the full model and
drawn beside the ranked ones (a published design, the one on the bench, a competitor's)::

    [[reference_designs]]
    name = "paper"                 # a label (letters, digits, spaces, '_', '-', '.')
    A_r0 = "0.1 mm^2"
    d = "1 mm"
    bender = "CMBR08"
    x0 = "fail-safe"               # "fail-safe" | "minimum" | "free" | a length such as "58 um";
                                   # default: the study's x0 rule

The x0 rules are those of ``[design_space] x0`` (eq 34 fail-safe, the least x0 meeting eq 32,
or the free x0 rule of the sweep), applied to this design's A_r0, d and bender; resolved by the
exploration layer (:func:`explorer.analysis.designs.point.resolve_x0`). A reference design keeps
its own x0 whatever the design space's rule is.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from explorer.core.errors import StudyError
from explorer.core.units import format_quantity, parse_quantity
from explorer.inputs.study._section import Section, nearest
from explorer.physics.constraints import X0_RULES

__all__ = ["ReferenceDesign", "parse_reference_designs", "SECTION", "X0_RULES"]

_KEYS = ("name", "A_r0", "d", "bender", "x0")
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9 _.\-]{0,63}$")


@dataclass(frozen=True)
class ReferenceDesign:
    """One reference design (SI): ``x0`` a length [m] or a rule name, None for the study's rule."""

    name: str
    A_r0: float
    d: float
    bender: str
    x0: float | str | None = None


def _one(item, here: str) -> ReferenceDesign:
    if not isinstance(item, dict):
        raise StudyError(f"{here}: write a [[reference_designs]] table with name, A_r0, d, bender (and x0)")
    for k in item:
        if k not in _KEYS:
            raise StudyError(f"{here}: unknown key {k!r}{nearest(k, _KEYS)}")
    for k in ("name", "A_r0", "d", "bender"):
        if k not in item:
            raise StudyError(f"{here}: missing {k!r} (a reference design has name, A_r0, d, bender and x0)")
    name = item["name"]
    if not isinstance(name, str) or not _NAME.match(name):
        raise StudyError(
            f"{here}.name: {name!r}; letters, digits, spaces, '_', '-', '.', at most 64 characters"
        )
    A = parse_quantity(item["A_r0"], "m^2", f"{here}.A_r0")
    d = parse_quantity(item["d"], "m", f"{here}.d")
    for key, v in (("A_r0", A), ("d", d)):
        if not v > 0:
            raise StudyError(f"{here}.{key}: {item[key]!r} must be > 0")
    if not isinstance(item["bender"], str):
        raise StudyError(f"{here}.bender: {item['bender']!r} must be a bender name")
    x0 = item.get("x0")
    if isinstance(x0, str) and x0.strip() in X0_RULES:
        x0 = x0.strip()
    elif x0 is not None:
        if isinstance(x0, str) and not any(ch.isdigit() for ch in x0):
            raise StudyError(
                f'{here}.x0: {x0!r} is not allowed; write "fail-safe", "minimum", "free" or a length'
            )
        x0 = parse_quantity(x0, "m", f"{here}.x0")
        if x0 < 0:
            raise StudyError(f"{here}.x0: {item['x0']!r} must be >= 0")
    return ReferenceDesign(name, A, d, item["bender"], x0)


def parse_reference_designs(value, where: str) -> tuple[ReferenceDesign, ...]:
    """The ``[[reference_designs]]`` array of tables (an absent section: none)."""
    if value == {}:
        return ()
    if not isinstance(value, list):
        raise StudyError(f"{where} [[reference_designs]]: write one [[reference_designs]] table per design")
    out = tuple(_one(item, f"{where} [[reference_designs]][{i}]") for i, item in enumerate(value))
    names = [r.name for r in out]
    for n in names:
        if names.count(n) > 1:
            raise StudyError(f"{where} [[reference_designs]]: the name {n!r} is used twice")
    return out


def _dump(refs) -> list:
    out = []
    for r in refs:
        rec = {
            "name": r.name,
            "A_r0": format_quantity(r.A_r0, "m^2"),
            "d": format_quantity(r.d, "m"),
            "bender": r.bender,
        }
        if r.x0 is not None:
            rec["x0"] = r.x0 if isinstance(r.x0, str) else format_quantity(r.x0, "m")
        out.append(rec)
    return out


def _schema() -> dict:
    return {
        "type": "array",
        "title": "[[reference_designs]]",
        "items": {
            "type": "object",
            "additionalProperties": False,
            "required": ["name", "A_r0", "d", "bender"],
            "properties": {
                "name": {"type": "string"},
                "A_r0": {"type": "string"},
                "d": {"type": "string"},
                "bender": {"type": "string"},
                "x0": {"anyOf": [{"enum": list(X0_RULES)}, {"type": "string"}]},
            },
        },
    }


def _check(study, where: str) -> None:
    names = study.catalog.names
    for i, r in enumerate(study.reference_designs):
        if r.bender not in names:
            raise StudyError(
                f"{where} [[reference_designs]][{i}].bender: unknown bender {r.bender!r}; "
                f"known: {', '.join(names)}"
            )


SECTION = Section(
    "reference_designs", lambda t, ctx: parse_reference_designs(t, ctx.where), tuple, _dump, _schema, _check
)
