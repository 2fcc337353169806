"""What every study section shares: the :class:`Section` record the study registers, the
parser of a section backed by a parameter dataclass, and the helpers of the error messages.

A section is one TOML table of a study file. Its module defines the frozen dataclass the
table parses into and a :class:`Section` naming how to parse it, its default, its resolved
(TOML-ready, SI unit strings) form and its JSON Schema. :class:`explorer.inputs.study.Study` holds one
field per section, declared with :func:`section`; parsing, :meth:`Study.resolved`,
:meth:`Study.content_hash` and ``explorer schema`` all walk those fields.
"""

from __future__ import annotations

import dataclasses
import difflib
import typing
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from explorer.core.errors import StudyError
from explorer.core.units import format_quantity, parse_quantity

__all__ = [
    "Section",
    "ParseContext",
    "section",
    "nearest",
    "check_table",
    "parse_dataclass_section",
    "dataclass_to_dict",
    "dataclass_section",
    "dataclass_schema",
    "quantity_schema",
    "MAY_BE_ZERO",
]


@dataclass
class ParseContext:
    """What a section parser may need beyond its own table: the file (``where``, for the
    messages), its directory (``base``, for relative paths) and the whole study table."""

    where: str
    base: Path | None = None
    data: dict = field(default_factory=dict)
    #: values other parsers leave for the study (the catalog the design space loaded)
    extras: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Section:
    """One study section: ``[name]`` of the file, parsed into the Study field of that name.

    parse(table, ctx) -> value        the table as given (a dict), checked; raises StudyError
    default() -> value                the value when the file has no such table (None: optional)
    dump(value) -> dict               the resolved form the parser reads back (SI unit strings)
    schema() -> dict                  JSON Schema of the table
    check(study, where) -> None       cross-section checks once the whole study is built
    """

    name: str
    parse: Callable[[Any, ParseContext], Any]
    default: Callable[[], Any]
    dump: Callable[[Any], Any]
    schema: Callable[[], dict]
    check: Callable[[Any, str], None] | None = None


def section(spec: Section, *, compare: bool = True):
    """A :class:`explorer.inputs.study.Study` field holding section ``spec`` (its default when absent)."""
    return field(default_factory=spec.default, metadata={"section": spec}, compare=compare)


def nearest(key: str, known) -> str:
    """``; did you mean 'x'?`` for the nearest known key, else the list of known keys."""
    close = difflib.get_close_matches(key, list(known), n=1, cutoff=0.5)
    return f"; did you mean {close[0]!r}?" if close else f"; known: {', '.join(sorted(known))}"


def check_table(where: str, section: str, table, known=None, *, list_known: bool = False) -> dict:
    """``table`` when it is a TOML table whose keys are all in ``known`` (when given); else one
    StudyError naming the file, the table (``section``, a dotted TOML name such as ``fit.bounds``;
    empty when ``where`` names it already) and the nearest known key, and with ``list_known``
    every known key (the study's sections and the calibration file's tables share this check)."""
    at = f"{where} [{section}]" if section else where
    if not isinstance(table, dict):
        raise StudyError(f"{at} must be a table of keys, not {table!r}")
    if known is not None:
        for key in table:
            if key not in known:
                listed = f"; allowed: {', '.join(known)}" if list_known else ""
                raise StudyError(f"{at}: unknown key {key!r}{nearest(key, known)}{listed}")
    return table


#: quantities that may be zero (every other one must be > 0; none may be negative)
MAY_BE_ZERO = frozenset(
    {
        "radial_clearance",
        "flow_angle",
        "dead_volume",
        "damping",  # [main_stage]
        "air_fraction",  # [oil]
        "x_min",
        "C_rb",
        "C_stop",
        "spool_stop_damping",  # [pilot]
        "bw_alpha",
        "bw_dv",
        "bw_beta",
        "bw_delta",
        "K_I",
        "K_D",
        "integrator_bleed",
        "compensation_gain",
        "compensation_voltage",  # [controller]
    }
)


def _is_bool(f) -> bool:
    return isinstance(f.default, bool) or f.type in ("bool", "bool | None", bool)


def _is_int(f) -> bool:
    return isinstance(f.default, int) and not isinstance(f.default, bool)


def parse_dataclass_section(cls, table: dict, where: str, section: str):
    """Build dataclass ``cls`` from a study table, reading units and choices from field metadata."""
    table = check_table(where, section, table)
    fields_ = {f.name: f for f in dataclasses.fields(cls) if f.init}
    kw = {}
    for key, value in table.items():
        here = f"{where} [{section}].{key}"
        if key not in fields_:
            raise StudyError(f"{where} [{section}]: unknown key {key!r}{nearest(key, fields_)}")
        f = fields_[key]
        unit = f.metadata.get("unit")
        choices = f.metadata.get("choices")
        if choices is not None:
            if value not in choices:
                raise StudyError(
                    f"{here}: {value!r} is not allowed; choose one of " + ", ".join(repr(c) for c in choices)
                )
            kw[key] = value
        elif unit is not None:
            kw[key] = parse_quantity(value, unit, here)
            if _is_int(f):
                if kw[key] != int(kw[key]):
                    raise StudyError(f"{here}: {value!r} must be a whole number")
                kw[key] = int(kw[key])
            if kw[key] < 0 or (kw[key] == 0 and key not in MAY_BE_ZERO):
                bound = ">= 0" if key in MAY_BE_ZERO else "> 0"
                raise StudyError(f"{here}: {value!r} must be {bound}")
        elif _is_bool(f):
            if not isinstance(value, bool):
                raise StudyError(f"{here}: {value!r} must be true or false")
            kw[key] = value
        elif _is_int(f):
            if not isinstance(value, int) or isinstance(value, bool):
                raise StudyError(f"{here}: {value!r} must be a whole number")
            kw[key] = value
        elif isinstance(f.default, float):
            if not isinstance(value, (int, float)) or isinstance(value, bool):
                raise StudyError(f"{here}: {value!r} must be a number")
            kw[key] = float(value)
        else:
            kw[key] = value
    try:
        return cls(**kw)
    except (TypeError, ValueError) as exc:
        if isinstance(exc, StudyError):
            raise
        raise StudyError(f"{where} [{section}]: {exc}") from None


def dataclass_to_dict(obj) -> dict:
    """The resolved form of a parameter dataclass: quantities as SI unit strings, None left out."""
    out = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        unit = f.metadata.get("unit")
        if value is None:
            continue
        if unit is not None and isinstance(value, (int, float)) and not isinstance(value, bool):
            out[f.name] = format_quantity(float(value), unit) if unit else float(value)
        else:
            out[f.name] = value
    return out


def quantity_schema(unit: str, description: str = "") -> dict:
    """JSON Schema of a quantity: a string with a unit (or a plain number when dimensionless)."""
    if unit:
        out = {
            "type": "string",
            "pattern": r"^\s*[-+0-9.]",
            "description": (description + " " if description else "")
            + f"[{unit} or any unit of that dimension]",
        }
    else:
        out = {"type": ["number", "string"], "description": description or "dimensionless"}
    return out


def dataclass_schema(cls, title: str = "") -> dict:
    """JSON Schema of a table parsed by :func:`parse_dataclass_section` (from the field metadata)."""
    hints = typing.get_type_hints(cls)
    props = {}
    for f in dataclasses.fields(cls):
        if not f.init:
            continue
        doc = f.metadata.get("doc", "")
        unit = f.metadata.get("unit")
        choices = f.metadata.get("choices")
        if choices is not None:
            p = {"enum": list(choices)}
        elif unit is not None:
            p = quantity_schema(unit, doc)
            if _is_int(f):
                p = {"type": ["integer", "string"]}
        elif _is_bool(f) or hints.get(f.name) in (bool, bool | None):
            p = {"type": "boolean"}
        elif _is_int(f):
            p = {"type": "integer"}
        elif isinstance(f.default, float):
            p = {"type": "number"}
        else:
            p = {}
        if doc and "description" not in p:
            p["description"] = doc
        default = f.default if f.default is not dataclasses.MISSING else None
        if default is not None and unit is None and isinstance(default, (bool, int, float, str)):
            p["default"] = default
        props[f.name] = p
    return {
        "type": "object",
        "title": title or cls.__name__,
        "description": (cls.__doc__ or "").strip(),
        "properties": props,
        "additionalProperties": False,
    }


def dataclass_section(name: str, cls, *, check=None) -> Section:
    """The :class:`Section` of a parameter dataclass (its fields' metadata are the keys)."""
    return Section(
        name=name,
        parse=lambda table, ctx: parse_dataclass_section(cls, table, ctx.where, name),
        default=cls,
        dump=dataclass_to_dict,
        schema=lambda: dataclass_schema(cls, f"[{name}]"),
        check=check,
    )
