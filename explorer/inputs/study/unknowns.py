"""Section ``[unknowns]``: the parameters the paper leaves open, the ranges they may take and
how the band of each full-model metric over them is sampled.

    [unknowns]
    enabled = true                # bands of every confirmed design's metrics
    samples = 16                  # Sobol points (a power of 2), plus the nominal
    seed = 0
    robust = false                # true: the requirements are checked at the band's worst case
    bw_dv = { min = 0.15, max = 0.29 }          # replace one range (SI; a unit for dimensioned ones)
    bulk_modulus = { min = "1.3 GPa", max = "1.9 GPa" }
    air_fraction = "off"                        # keep one at its nominal value

The defaults, their reasons and sources: :data:`explorer.physics.unknowns.DEFAULT_UNKNOWNS`. With
``[tuning] mode = "auto"`` the derivative filter N is a tuned gain, not an unknown, and
leaves the sample (an auto-tuned controller is built with the N it was tuned with).

``robust`` lives here rather than in ``[requirements]``: it says which value of the band the
requirements are checked on, and a band exists only where this section is enabled.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from explorer.core.errors import StudyError
from explorer.core.units import format_quantity, parse_quantity
from explorer.inputs.study._section import Section, check_table, nearest, quantity_schema
from explorer.physics.unknowns import DEFAULT_UNKNOWNS, Unknown

__all__ = ["UnknownsSpec", "parse_unknowns", "study_unknowns", "SECTION"]

_NAMES = tuple(u.name for u in DEFAULT_UNKNOWNS)
_OPTIONS = ("enabled", "samples", "seed", "robust")


@dataclass(frozen=True)
class UnknownsSpec:
    """Section ``[unknowns]``: the unknowns in force (ranges SI), the sample, robust checks."""

    unknowns: tuple[Unknown, ...] = DEFAULT_UNKNOWNS
    enabled: bool = True
    samples: int = 16
    seed: int = 0
    robust: bool = False

    def for_tuning(self, auto: bool) -> tuple[Unknown, ...]:
        """The unknowns of a design whose controller is auto-tuned (``auto``: without the
        derivative filter, which the tuning sets) or fixed (all)."""
        return tuple(u for u in self.unknowns if not (auto and u.field == "controller.filter_coefficient"))


def study_unknowns(study) -> tuple[Unknown, ...]:
    """The unknowns in force in ``study`` (its ``[unknowns]`` ranges; the defaults without one)."""
    spec = getattr(study, "unknowns", None)
    return tuple(spec.unknowns) if spec is not None else DEFAULT_UNKNOWNS


def _value(v, u: Unknown, here: str) -> float:
    if u.unit == "":
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise StudyError(f"{here}: {v!r} must be a number (dimensionless)")
        v = float(v)
        if not math.isfinite(v):
            raise StudyError(f"{here}: {v!r} must be finite")
        return v
    return parse_quantity(v, u.unit, here)


def parse_unknowns(table, where: str) -> UnknownsSpec:
    table = check_table(where, "unknowns", table)
    kw: dict = {}
    by_name = {u.name: u for u in DEFAULT_UNKNOWNS}
    for key, value in table.items():
        here = f"{where} [unknowns].{key}"
        if key in ("enabled", "robust"):
            if not isinstance(value, bool):
                raise StudyError(f"{here}: {value!r} must be true or false")
            kw[key] = value
        elif key in ("samples", "seed"):
            lo = 2 if key == "samples" else 0
            if not isinstance(value, int) or isinstance(value, bool) or value < lo:
                raise StudyError(f"{here}: {value!r} must be a whole number >= {lo}")
            if key == "samples" and (value & (value - 1) or value > 1024):
                raise StudyError(
                    f"{here}: {value} must be a power of 2 from 2 to 1024 (a Sobol sample's balance)"
                )
            kw[key] = value
        elif key in by_name:
            u = by_name[key]
            if value == "off" or value is False:
                by_name[key] = None
                continue
            if not isinstance(value, dict) or set(value) != {"min", "max"}:
                raise StudyError(
                    f"{here}: {value!r}; write {{ min = ..., max = ... }} (SI unit {u.unit or 'none'}) "
                    f'or "off"'
                )
            lo, hi = _value(value["min"], u, f"{here}.min"), _value(value["max"], u, f"{here}.max")
            if not lo < hi or (u.scale == "log" and lo <= 0):
                raise StudyError(
                    f"{here}: needs min < max{' and min > 0 (sampled in log)' if u.scale == 'log' else ''}, "
                    f"got [{lo:g}, {hi:g}]"
                )
            if (lo, hi) != (u.low, u.high):
                by_name[key] = dataclasses.replace(
                    u, low=lo, high=hi, source=f"the study's range (the default's reason: {u.source})"
                )
        else:
            raise StudyError(f"{where} [unknowns]: unknown key {key!r}{nearest(key, _OPTIONS + _NAMES)}")
    kw["unknowns"] = tuple(u for u in by_name.values() if u is not None)
    return UnknownsSpec(**kw)


def _dump(spec: UnknownsSpec) -> dict:
    out: dict = {"enabled": spec.enabled, "samples": spec.samples, "seed": spec.seed, "robust": spec.robust}
    present = {u.name: u for u in spec.unknowns}
    for name in _NAMES:
        u = present.get(name)
        if u is None:
            out[name] = "off"
        elif u.unit:
            out[name] = {"min": format_quantity(u.low, u.unit), "max": format_quantity(u.high, u.unit)}
        else:
            out[name] = {"min": u.low, "max": u.high}
    return out


def _schema() -> dict:
    props: dict = {
        "enabled": {"type": "boolean", "default": True, "description": "bands of every confirmed design"},
        "samples": {
            "type": "integer",
            "minimum": 2,
            "maximum": 1024,
            "default": 16,
            "description": "Sobol points over the unknowns (a power of 2), plus the nominal",
        },
        "seed": {"type": "integer", "minimum": 0, "default": 0, "description": "seed of the Sobol sample"},
        "robust": {
            "type": "boolean",
            "default": False,
            "description": "check the requirements at the band's worst case, not the nominal",
        },
    }
    for u in DEFAULT_UNKNOWNS:
        q = quantity_schema(u.unit) if u.unit else {"type": "number"}
        props[u.name] = {
            "anyOf": [
                {
                    "type": "object",
                    "additionalProperties": False,
                    "required": ["min", "max"],
                    "properties": {"min": q, "max": q},
                },
                {"const": "off"},
            ],
            "description": f"range of {u.field} (default {u.low:g} to {u.high:g} {u.unit})",
        }
    return {
        "type": "object",
        "title": "[unknowns]",
        "additionalProperties": False,
        "description": "parameters the paper leaves open (explorer.physics.unknowns)",
        "properties": props,
    }


SECTION = Section("unknowns", lambda t, ctx: parse_unknowns(t, ctx.where), UnknownsSpec, _dump, _schema)
