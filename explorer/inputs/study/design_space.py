"""Section ``[design_space]``: what the sweep and the optimiser range over.

    A_r0 = {min, max, n, scale}, d = {...},
    x0 = "free" | "fail-safe" | "minimum" | {min, max, n, scale}, x0_points = 32,
    benders = "all" | [names], catalog = "file.csv"

x0 (the bender's pre-compression) is a design variable by default (``"free"``): the sweep gives
each (A_r0, d, bender) an axis of ``x0_points`` values from the lower bound (eq (34)'s fail-safe
value when the fail-safe constraint is on, else eq (32)'s minimum) to the stroke limit
L_max − x_max, and keeps the x0 of that axis that serves the objective and the yield
(:mod:`explorer.analysis.survey.grid_sweep`). ``"fail-safe"`` or ``"minimum"`` pins x0 to that
rule; a range or a list sweeps those values.

A range is ``{min, max, n, scale}`` (unit strings), a list of values, or one value.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from explorer.core.errors import CatalogError, StudyError
from explorer.core.units import format_quantity, parse_quantity
from explorer.inputs.catalog import Catalog, load_catalog
from explorer.inputs.study._section import ParseContext, Section, check_table, nearest, quantity_schema
from explorer.physics.constraints import DEFAULT_X0_POINTS, X0_RULES

__all__ = [
    "Range",
    "DesignSpace",
    "parse_range",
    "parse_design_space",
    "X0_RULES",
    "DEFAULT_X0_POINTS",
    "MAX_AXIS",
    "MAX_POINTS",
    "SECTION",
]

#: grid size limits: the sweep runs about 3e8 points/s on one core, in bounded memory
MAX_AXIS = 1_000_000

MAX_POINTS = 2_000_000_000


@dataclass(frozen=True)
class Range:
    """A swept quantity: ``n`` values from ``min`` to ``max`` [SI], ``scale`` "lin" or "log";
    or explicit ``values``."""

    min: float
    max: float
    n: int = 1
    scale: str = "lin"
    explicit: tuple[float, ...] | None = None

    def values(self) -> np.ndarray:
        if self.explicit is not None:
            return np.asarray(self.explicit, dtype=float)
        if self.n == 1:
            return np.array([self.min])
        if self.scale == "log":
            return np.geomspace(self.min, self.max, self.n)
        return np.linspace(self.min, self.max, self.n)

    def to_dict(self, unit: str) -> Any:
        if self.explicit is not None:
            return [format_quantity(v, unit) for v in self.explicit]
        return {
            "min": format_quantity(self.min, unit),
            "max": format_quantity(self.max, unit),
            "n": self.n,
            "scale": self.scale,
        }


@dataclass(frozen=True)
class DesignSpace:
    """What the sweep and the optimiser range over (section ``[design_space]``)."""

    A_r0: Range = Range(0.05e-6, 0.40e-6, 141)
    d: Range = Range(0.4e-3, 1.6e-3, 121)
    x0: str | Range = "free"
    benders: tuple[str, ...] | str = "all"
    catalog: str | None = None
    x0_points: int = DEFAULT_X0_POINTS

    @property
    def x0_rule(self) -> str | None:
        return self.x0 if isinstance(self.x0, str) else None

    @property
    def x0_free(self) -> bool:
        """Whether x0 is a design variable (the sweep's x0 axis from the lower bound to the stroke limit)."""
        return self.x0 == "free"

    @property
    def n_x0(self) -> int:
        """x0 values per (A_r0, d, bender) on the sweep's grid."""
        if self.x0_free:
            return self.x0_points
        return 1 if isinstance(self.x0, str) else len(self.x0.values())


def _parse_range(value, unit: str, here: str, *, positive=True) -> Range:
    if isinstance(value, (str, int, float)) and not isinstance(value, bool):
        v = parse_quantity(value, unit, here)
        rng = Range(v, v, 1)
    elif isinstance(value, list):
        if not value:
            raise StudyError(f"{here}: empty list of values")
        vals = tuple(parse_quantity(v, unit, f"{here}[{i}]") for i, v in enumerate(value))
        rng = Range(min(vals), max(vals), len(vals), "lin", vals)
    elif isinstance(value, dict):
        allowed = {"min", "max", "n", "scale"}
        for k in value:
            if k not in allowed:
                raise StudyError(f"{here}: unknown key {k!r}{nearest(k, allowed)}")
        for k in ("min", "max"):
            if k not in value:
                raise StudyError(f"{here}: missing {k!r} (a range is {{min, max, n, scale}})")
        lo = parse_quantity(value["min"], unit, f"{here}.min")
        hi = parse_quantity(value["max"], unit, f"{here}.max")
        n = value.get("n", 1 if lo == hi else 50)
        if not isinstance(n, int) or isinstance(n, bool) or n < 1:
            raise StudyError(f"{here}.n: {n!r} must be a whole number >= 1")
        scale = value.get("scale", "lin")
        if scale not in ("lin", "log"):
            raise StudyError(f"{here}.scale: {scale!r} is not allowed; choose 'lin' or 'log'")
        if hi < lo:
            raise StudyError(f"{here}: max {value['max']!r} is below min {value['min']!r}")
        if n > 1 and hi == lo:
            raise StudyError(f"{here}: n = {n} but min = max")
        if n == 1 and hi != lo:
            raise StudyError(f"{here}: n = 1 but min != max; give n >= 2, or min = max for one value")
        if n > MAX_AXIS:
            raise StudyError(f"{here}: n = {n}; at most {MAX_AXIS} values on one axis")
        if scale == "log" and lo <= 0:
            raise StudyError(f"{here}: a log range needs min > 0, got {value['min']!r}")
        rng = Range(lo, hi, n, scale)
    else:
        raise StudyError(f'{here}: {value!r} is not a range; write {{min = "…", max = "…", n = …}}')
    vals = rng.values()
    if positive and np.any(vals <= 0):
        raise StudyError(f"{here}: values must be > 0")
    if not positive and np.any(vals < 0):
        raise StudyError(f"{here}: values must be >= 0")
    return rng


def _parse_design_space(table, where: str, base: Path | None) -> tuple[DesignSpace, Catalog]:
    table = check_table(where, "design_space", table, {"A_r0", "d", "x0", "x0_points", "benders", "catalog"})
    ds = DesignSpace()
    kw: dict[str, Any] = {}
    if "A_r0" in table:
        kw["A_r0"] = _parse_range(table["A_r0"], "m^2", f"{where} [design_space].A_r0")
    if "d" in table:
        kw["d"] = _parse_range(table["d"], "m", f"{where} [design_space].d")
    if "x0" in table:
        x0 = table["x0"]
        if isinstance(x0, str) and x0.strip() in X0_RULES:
            kw["x0"] = x0.strip()
        elif isinstance(x0, str) and not any(ch.isdigit() for ch in x0):
            raise StudyError(
                f'{where} [design_space].x0: {x0!r} is not allowed; write "free", "fail-safe", '
                f'"minimum" or a range {{min, max, n}}'
            )
        else:
            kw["x0"] = _parse_range(x0, "m", f"{where} [design_space].x0", positive=False)
    if "x0_points" in table:
        n = table["x0_points"]
        if not isinstance(n, int) or isinstance(n, bool) or not 2 <= n <= 4096:
            raise StudyError(
                f"{where} [design_space].x0_points: {n!r} must be a whole number from 2 to 4096 "
                f"(x0 values per design on the free x0 axis)"
            )
        if kw.get("x0", ds.x0) != "free":
            raise StudyError(
                f'{where} [design_space].x0_points: applies to x0 = "free" only (x0 is {kw.get("x0", ds.x0)!r})'
            )
        kw["x0_points"] = n
    catalog_path = None
    if "catalog" in table:
        c = table["catalog"]
        if not isinstance(c, str) or not c:
            raise StudyError(f"{where} [design_space].catalog: {c!r} must be a file name")
        p = Path(c)
        if not p.is_absolute() and base is not None:
            p = base / p
        catalog_path = str(p.resolve())
        kw["catalog"] = catalog_path  # absolute: the resolved study.json reruns from anywhere
    try:
        catalog = load_catalog(catalog_path)
    except CatalogError as exc:
        raise CatalogError(f"{where} [design_space].catalog: {exc}") from None
    if "benders" in table:
        b = table["benders"]
        if b == "all":
            kw["benders"] = "all"
        elif isinstance(b, list) and b and all(isinstance(x, str) for x in b):
            for name in b:
                if name not in catalog.names:
                    raise CatalogError(
                        f"unknown bender {name!r} in {where} [design_space].benders; "
                        f"known: {', '.join(catalog.names)}"
                    )
            if len(set(b)) != len(b):
                raise StudyError(f"{where} [design_space].benders: a bender is named twice: {b}")
            kw["benders"] = tuple(b)
        else:
            raise StudyError(
                f'{where} [design_space].benders: {b!r}; write "all" or a list of names '
                f"from {', '.join(catalog.names)}"
            )
    return dataclasses.replace(ds, **kw), catalog


parse_range = _parse_range


def parse_design_space(table, where: str, base: Path | None) -> tuple[DesignSpace, Catalog]:
    """The design space and the catalog it names (default: the bundled one)."""
    return _parse_design_space(table, where, base)


def _parse(table, ctx: ParseContext) -> DesignSpace:
    ds, catalog = _parse_design_space(table, ctx.where, ctx.base)
    ctx.extras["catalog"] = catalog
    return ds


def _dump(ds: DesignSpace, benders=None) -> dict:
    out = {
        "A_r0": ds.A_r0.to_dict("m^2"),
        "d": ds.d.to_dict("m"),
        "x0": ds.x0 if isinstance(ds.x0, str) else ds.x0.to_dict("m"),
        **({"x0_points": ds.x0_points} if ds.x0_free else {}),
        "benders": list(benders)
        if benders is not None
        else (ds.benders if isinstance(ds.benders, str) else list(ds.benders)),
    }
    if ds.catalog is not None:
        out["catalog"] = ds.catalog
    return out


def _range_schema(unit: str, what: str) -> dict:
    q = quantity_schema(unit)
    return {
        "description": what,
        "anyOf": [
            q,
            {"type": "array", "items": q, "minItems": 1},
            {
                "type": "object",
                "additionalProperties": False,
                "required": ["min", "max"],
                "properties": {
                    "min": q,
                    "max": q,
                    "n": {"type": "integer", "minimum": 1, "maximum": MAX_AXIS},
                    "scale": {"enum": ["lin", "log"]},
                },
            },
        ],
    }


def _schema() -> dict:
    return {
        "type": "object",
        "title": "[design_space]",
        "additionalProperties": False,
        "description": (DesignSpace.__doc__ or "").strip(),
        "properties": {
            "A_r0": _range_schema("m^2", "fixed-orifice area A_r0"),
            "d": _range_schema("m", "nozzle diameter d"),
            "x0": {"anyOf": [{"enum": list(X0_RULES)}, _range_schema("m", "pre-compression x0")]},
            "x0_points": {
                "type": "integer",
                "minimum": 2,
                "maximum": 4096,
                "default": DEFAULT_X0_POINTS,
                "description": 'x0 values per (A_r0, d, bender) on the free x0 axis (x0 = "free")',
            },
            "benders": {
                "anyOf": [
                    {"const": "all"},
                    {"type": "array", "items": {"type": "string"}, "minItems": 1, "uniqueItems": True},
                ]
            },
            "catalog": {
                "type": "string",
                "minLength": 1,
                "description": "bender catalog CSV (relative to the study file)",
            },
        },
    }


def _check(study, where: str) -> None:
    """The grid is not larger than the sweep handles."""
    ds = study.design_space
    n_x0 = ds.n_x0
    points = len(ds.A_r0.values()) * len(ds.d.values()) * n_x0 * len(study.benders)
    if points > MAX_POINTS:
        raise StudyError(
            f"{where} [design_space]: {points:.3g} design points; at most {MAX_POINTS:.0e} "
            f"(coarsen a range, or split the study)"
        )


SECTION = Section("design_space", _parse, DesignSpace, _dump, _schema, check=_check)
