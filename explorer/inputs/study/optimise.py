"""Section ``[optimise]``: objective and requirements of :func:`explorer.analysis.optimise.optimise`.

Study-file form (quantities are strings with a unit, parsed by :func:`explorer.core.units.parse_quantity`)::

    [optimise]
    objective = "stroke_margin"     # or force_margin, min_normalised_margin, min_d, min_qvr
    points = 200                    # A_r0 values along the Pareto front
    solver = "CLARABEL"             # a conic solver cvxpy knows (SOC cones are needed)

    [optimise.requirements]
    qvr_max = "1.0 L/min"           # largest pilot flow (q_v,r)_max, eq (30)
    stroke_margin = "5 um"          # L_max - x_max - x0 >= this, eq (31)
    force_margin = "2 N"            # F_b,max + k_rb*x0 - F_flow0 >= this, eq (32)
    fail_safe = true                # x0 >= the eq-(34) value (default: the study's rule)
    seated_at_null = true           # shut at null after motion (default false): k_rb*x0 >= the
                                    # pressure force on the seat (p_null <= p_P) + K_dv*|n|
    d_min = "0.6 mm"                # nozzle diameter bounds, intersected with [design_space].d
    d_max = "1.2 mm"
    benders = ["CMBR07", "CMBR08"]  # catalog benders to consider (default: the study's)
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

from explorer.core.errors import CatalogError, StudyError
from explorer.core.units import DISPLAY_FACTOR as _F
from explorer.core.units import format_quantity, parse_quantity
from explorer.inputs.study._section import Section, check_table, quantity_schema
from explorer.inputs.study._section import nearest as _nearest

__all__ = [
    "OBJECTIVES",
    "SOLVERS",
    "SEATED_AT_NULL_DEFAULT",
    "Requirements",
    "OptimiseSpec",
    "parse_optimise_section",
    "parse_requirements",
    "SECTION",
]

#: objective name -> (what is optimised, display unit suffix, sense in words)
OBJECTIVES: dict[str, tuple[str, str, str]] = {
    "stroke_margin": ("stroke margin", "um", "largest L_max - x_max - x0 (eq 31)"),
    "force_margin": ("force margin", "N", "largest F_b,max + k_rb*x0 - F_flow0 (eq 32)"),
    "min_normalised_margin": (
        "smallest normalised margin",
        "",
        "largest min((L_max-x_max-x0)/L_max, (F_b,max+k_rb*x0-F_flow0)/F_b,max, 1-4*x_max/d)",
    ),
    "min_d": ("nozzle diameter", "mm", "smallest d: least null leakage (eqs 11, 14, 16)"),
    "min_qvr": (
        "pilot flow qvr_max",
        "lpm",
        "smallest (q_v,r)_max meeting the requirements, then the largest stroke margin there",
    ),
}

#: conic solvers with second-order cones that cvxpy can call
SOLVERS = ("CLARABEL", "SCS", "ECOS", "MOSEK")

#: requirement key -> SI unit (None: not a quantity)
_REQ_UNITS = {
    "qvr_max": "m^3/s",
    "stroke_margin": "m",
    "force_margin": "N",
    "d_min": "m",
    "d_max": "m",
    "fail_safe": None,
    "seated_at_null": None,
    "benders": None,
}

#: default of ``seated_at_null``: off, so that the optimiser keeps the sweep's constraint set
#: (31)-(34) and returns the sweep's best over the same lists (tests/analysis/test_optimiser.py); a
#: floating optimum is reported (x_null_um, q_null_lpm and a warning in optimum.json)
SEATED_AT_NULL_DEFAULT = False


@dataclass(frozen=True)
class Requirements:
    """What a design must meet (SI). ``None`` means "no requirement" (the study's own bound)."""

    qvr_max: float | None = None  # largest (q_v,r)_max [m^3/s]
    stroke_margin: float = 0.0  # smallest L_max - x_max - x0 [m]
    force_margin: float = 0.0  # smallest F_b,max + k_rb*x0 - F_flow0 [N]
    fail_safe: bool | None = None  # eq (34) on/off; None: the study's x0 rule decides
    seated_at_null: bool | None = None  # seated at null after motion; None: SEATED_AT_NULL_DEFAULT
    d_min: float | None = None  # [m]
    d_max: float | None = None  # [m]
    benders: tuple[str, ...] | None = None

    def to_table(self) -> dict:
        """The study-file form (SI unit strings), read back by :func:`parse_requirements`."""
        out = {}
        for f in fields(self):
            v = getattr(self, f.name)
            unit = _REQ_UNITS[f.name]
            if v is None:
                continue
            if f.name == "benders":
                out[f.name] = list(v)
            elif unit is None:
                out[f.name] = v
            else:
                out[f.name] = format_quantity(float(v), unit)
        return out

    def describe(self) -> list[str]:
        """Human-readable requirements, display units."""
        out = []
        if self.qvr_max is not None:
            out.append(f"qvr_max <= {self.qvr_max * _F['lpm']:.4g} L/min")
        if self.stroke_margin:
            out.append(f"stroke_margin >= {self.stroke_margin * _F['um']:.4g} um")
        if self.force_margin:
            out.append(f"force_margin >= {self.force_margin:.4g} N")
        if self.fail_safe is not None:
            out.append(f"fail_safe = {str(self.fail_safe).lower()}")
        if self.seated_at_null is not None:
            out.append(f"seated_at_null = {str(self.seated_at_null).lower()}")
        if self.d_min is not None:
            out.append(f"d >= {self.d_min * _F['mm']:.4g} mm")
        if self.d_max is not None:
            out.append(f"d <= {self.d_max * _F['mm']:.4g} mm")
        if self.benders is not None:
            out.append("benders = " + ", ".join(self.benders))
        return out


def parse_requirements(table, where: str = "<requirements>") -> Requirements:
    """Build :class:`Requirements` from a table of unit strings (``[optimise.requirements]``).

    Raises
    ------
    StudyError
        Unknown key (naming the nearest known one), bad unit or value.
    """
    if isinstance(table, Requirements):
        return table
    here0 = f"{where} [optimise.requirements]"
    check_table(where, "optimise.requirements", table, _REQ_UNITS)
    kw = {}
    for key, value in table.items():
        here = f"{here0}.{key}"
        if key in ("fail_safe", "seated_at_null"):
            if not isinstance(value, bool):
                raise StudyError(f"{here}: {value!r} must be true or false")
            kw[key] = value
        elif key == "benders":
            if not (isinstance(value, list) and value and all(isinstance(x, str) for x in value)):
                raise StudyError(f'{here}: {value!r}; write a list of catalog names, e.g. ["CMBR08"]')
            if len(set(value)) != len(value):
                raise StudyError(f"{here}: a bender is named twice: {value}")
            kw[key] = tuple(value)
        else:
            v = parse_quantity(value, _REQ_UNITS[key], here)
            if key in ("qvr_max", "d_min", "d_max") and not v > 0:
                raise StudyError(f"{here}: {value!r} must be > 0")
            if key in ("stroke_margin", "force_margin") and v < 0:
                raise StudyError(
                    f"{here}: {value!r} must be >= 0 (a negative margin is a violated constraint)"
                )
            kw[key] = v
    if kw.get("d_min") is not None and kw.get("d_max") is not None and kw["d_min"] > kw["d_max"]:
        raise StudyError(f"{here0}: d_min {table['d_min']!r} is above d_max {table['d_max']!r}")
    return Requirements(**kw)


@dataclass(frozen=True)
class OptimiseSpec:
    """The parsed ``[optimise]`` section.

    ``requirements`` holds the study-file form (SI unit strings, JSON-ready, so that a resolved
    study reads back); :attr:`reqs` is the parsed :class:`Requirements`.
    """

    objective: str = "stroke_margin"
    points: int = 200
    solver: str = "CLARABEL"
    requirements: dict = field(default_factory=dict)

    @property
    def reqs(self) -> Requirements:
        return parse_requirements(self.requirements, "[optimise]")


def parse_optimise_section(table, where: str = "<study>") -> OptimiseSpec:
    """Validate a study file's ``[optimise]`` table and return an :class:`OptimiseSpec`.

    Raises
    ------
    StudyError
        Naming the file, the key and the nearest known key (or the allowed values).
    """
    check_table(where, "optimise", table, ("objective", "points", "solver", "requirements"))
    kw: dict = {}
    for key, value in table.items():
        here = f"{where} [optimise].{key}"
        if key == "objective":
            if not isinstance(value, str) or value not in OBJECTIVES:
                hint = _nearest(str(value), OBJECTIVES)
                raise StudyError(
                    f"{here}: {value!r} is not an objective{hint} (choose one of {', '.join(OBJECTIVES)})"
                )
            kw[key] = value
        elif key == "points":
            if not isinstance(value, int) or isinstance(value, bool) or not 2 <= value <= MAX_FRONT_POINTS:
                raise StudyError(f"{here}: {value!r} must be a whole number from 2 to {MAX_FRONT_POINTS}")
            kw[key] = value
        elif key == "solver":
            if not isinstance(value, str) or value.upper() not in SOLVERS:
                raise StudyError(f"{here}: {value!r} is not allowed; choose one of {', '.join(SOLVERS)}")
            kw[key] = value.upper()
        else:
            kw[key] = parse_requirements(value, where).to_table()
    return OptimiseSpec(**kw)


def _schema() -> dict:
    reqs = {
        "type": "object",
        "additionalProperties": False,
        "title": "[optimise.requirements]",
        "properties": {
            "qvr_max": quantity_schema("m^3/s", "largest pilot flow (q_v,r)_max, eq (30)"),
            "stroke_margin": quantity_schema("m", "L_max - x_max - x0 >= this, eq (31)"),
            "force_margin": quantity_schema("N", "F_b,max + k_rb*x0 - F_flow0 >= this, eq (32)"),
            "fail_safe": {
                "type": "boolean",
                "description": "x0 >= the eq-(34) value (default: the study's rule)",
            },
            "seated_at_null": {
                "type": "boolean",
                "description": "shut at null after motion: k_rb*x0 >= the pressure "
                "force plus the hysteresis remnant force (default false)",
            },
            "d_min": quantity_schema("m", "nozzle diameter lower bound"),
            "d_max": quantity_schema("m", "nozzle diameter upper bound"),
            "benders": {"type": "array", "items": {"type": "string"}, "minItems": 1, "uniqueItems": True},
        },
    }
    return {
        "type": "object",
        "title": "[optimise]",
        "additionalProperties": False,
        "properties": {
            "objective": {"enum": list(OBJECTIVES), "default": "stroke_margin"},
            "points": {"type": "integer", "minimum": 2, "maximum": MAX_FRONT_POINTS, "default": 200},
            "solver": {
                "type": "string",
                "description": "conic solver: " + ", ".join(SOLVERS),
                "default": "CLARABEL",
            },
            "requirements": reqs,
        },
    }


def _dump(spec: OptimiseSpec) -> dict:
    return {
        "objective": spec.objective,
        "points": spec.points,
        "solver": spec.solver,
        "requirements": dict(spec.requirements),
    }


#: the front is one convex solve per point and bender (about 2 ms): 2000 points of 6 benders
#: take about half a minute; more would only hang the run (9223372036854775807 did)
MAX_FRONT_POINTS = 2000


def _check(study, where: str) -> None:
    """[optimise.requirements].benders name benders of the study's catalog (checked at load:
    ``explorer run`` used to simulate first and fail afterwards, without naming the file)."""
    spec = study.optimise
    names = (spec.requirements or {}).get("benders") if spec is not None else None
    if not names:
        return
    for n in names:
        if n not in study.catalog.names:
            raise CatalogError(
                f"{where} [optimise.requirements].benders: unknown bender {n!r}"
                f"{_nearest(str(n), study.catalog.names)}"
            )


#: optional: ``Study.optimise`` is None unless the file has an ``[optimise]`` table
SECTION = Section(
    "optimise", lambda t, ctx: parse_optimise_section(t, ctx.where), lambda: None, _dump, _schema, _check
)
