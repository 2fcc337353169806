"""Section ``[tolerances]``: the manufacturing spread of each uncertain input of a design.

Each input has a distribution (:class:`Tolerance`): ``sd`` normal with an absolute standard
deviation, ``plus_minus`` uniform within ± an absolute half-width, ``rel_sd`` normal with a
relative standard deviation, ``rel_plus_minus`` uniform within ± a relative half-width::

    [tolerances]
    d = { sd = "2 um" }                   # nozzle bore (absolute kinds only)
    x0 = { plus_minus = "3 um" }          # pre-compression (absolute kinds only)
    A_r0 = { rel_sd = 0.03 }              # fixed orifice (relative kinds only)
    discharge_coefficient = { rel_sd = 0.03 }
    supply_pressure = { rel_sd = 0.01 }   # or { sd = "2 bar" }
    L_max = { rel_sd = 0.10 }             # every bender's catalog values (relative kinds only)
    F_b_max = { rel_sd = 0.10 }
    k_rb = { rel_sd = 0.10 }
    samples = 1024                        # Sobol' rounds up to a power of two
    method = "sobol"                      # or "lhs"
    seed = 20200513
    fail_safe_factor = 1.0                # eq (34) per sample: shut with no voltage
    q_null_max = "0.05 L/min"             # null leakage after motion as a yield constraint;
                                          # default: the study's q_null_lpm requirement; false: off
    enabled = true
    [tolerances.benders.CMBR08]           # one bender's own spreads
    L_max = { rel_sd = 0.05 }

A value of 0 removes a tolerance. The defaults and their sources are :data:`DEFAULT_TOLERANCES`
(references in :mod:`explorer.analysis.robust.tolerances`, which samples them through the model).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from explorer.core.errors import StudyError
from explorer.core.units import format_quantity, parse_quantity
from explorer.inputs.study._section import Section, nearest

__all__ = [
    "Tolerance",
    "Tolerances",
    "PARAMETERS",
    "BENDER_PARAMETERS",
    "KINDS",
    "METHODS",
    "DEFAULT_TOLERANCES",
    "parse_tolerances",
    "tolerances_to_dict",
    "SECTION",
]

#: uncertain inputs: name -> (SI unit, description); bender parameters are relative only
PARAMETERS = {
    "d": ("m", "nozzle bore d"),
    "x0": ("m", "pre-compression x0"),
    "A_r0": ("m^2", "fixed-orifice area A_r0"),
    "discharge_coefficient": ("", "discharge coefficient C_D of every orifice"),
    "supply_pressure": ("Pa", "supply pressure p_P"),
    "L_max": ("m", "bender free stroke L_max"),
    "F_b_max": ("N", "bender blocking force F_b,max"),
    "k_rb": ("N/m", "bender stiffness k_rb"),
}
BENDER_PARAMETERS = ("L_max", "F_b_max", "k_rb")
KINDS = ("sd", "plus_minus", "rel_sd", "rel_plus_minus")


@dataclass(frozen=True)
class Tolerance:
    """The spread of one input: ``kind`` (see :data:`KINDS`), ``value`` (SI for ``sd`` and
    ``plus_minus``, a fraction for the relative kinds) and where the default comes from."""

    parameter: str
    kind: str
    value: float
    source: str = ""

    @property
    def relative(self) -> bool:
        return self.kind.startswith("rel_")

    @property
    def normal(self) -> bool:
        return self.kind.endswith("sd")

    @property
    def sd(self) -> float:
        """Standard deviation (SI or relative) of the distribution."""
        return self.value if self.normal else self.value / math.sqrt(3.0)

    def text(self) -> str:
        unit = PARAMETERS[self.parameter][0]
        if self.relative:
            return f"{'sd' if self.normal else '±'} {self.value * 100:g} %"
        return f"{'sd' if self.normal else '±'} {format_quantity(self.value, unit)}"


#: the defaults, each with its reason
DEFAULT_TOLERANCES: tuple[Tolerance, ...] = (
    Tolerance(
        "d",
        "sd",
        2e-6,
        "nozzle bore ~1 mm drilled and reamed to IT7: a 10 um band over 1-3 mm (ISO 286-1 "
        "Table 1), taken as +-2.5 sd",
    ),
    Tolerance(
        "x0",
        "plus_minus",
        3e-6,
        "pre-compression set by a ground shim: thickness to IT6, a 6 um band (ISO 286-1, "
        "1-3 mm), uniform within +-3 um",
    ),
    Tolerance(
        "A_r0",
        "rel_sd",
        0.03,
        "fixed orifice ~0.36 mm bore drilled to IT7 (10 um band): +-1.4 % in diameter, "
        "+-2.8 % in area, taken as 1 sd (3 %)",
    ),
    Tolerance(
        "discharge_coefficient",
        "rel_sd",
        0.03,
        "sharp-edged orifices scatter +-1.4 % with the head alone (Britannica 11th ed., "
        "Hydraulics, Smith/Mair data); burrs and chamfers of small drilled holes add a few "
        "per cent: 3 % sd",
    ),
    Tolerance(
        "supply_pressure",
        "rel_sd",
        0.01,
        "pressure-compensated pump or reducing valve holding the supply within a few bar "
        "at 210 bar: 1 % sd (2.1 bar); a physical estimate, not a datasheet value",
    ),
    Tolerance(
        "L_max",
        "rel_sd",
        0.10,
        "piezo bender catalog tolerance +-20 % on displacement (R-Photronics MTP data sheet; "
        "Noliac's own sheets not found) as +-2 sd",
    ),
    Tolerance(
        "F_b_max",
        "rel_sd",
        0.10,
        "blocking force scales with the same piezo coefficient as the stroke: as L_max",
    ),
    Tolerance(
        "k_rb",
        "rel_sd",
        0.10,
        "piezo bender catalog tolerance +-20 % on stiffness (R-Photronics MTP data sheet) as +-2 sd",
    ),
)

METHODS = ("sobol", "lhs")


@dataclass(frozen=True)
class Tolerances:
    """The ``[tolerances]`` of a study: one :class:`Tolerance` per uncertain input (a value of 0
    removes it), per-bender overrides of the catalog spreads, and the sampling."""

    items: tuple[Tolerance, ...] = DEFAULT_TOLERANCES
    bender_overrides: tuple[tuple[str, Tolerance], ...] = ()
    samples: int = 1024
    method: str = "sobol"
    seed: int = 20200513
    fail_safe_factor: float = 1.0
    enabled: bool = True
    #: largest null leakage per valve after motion [m^3/s] counted as a constraint of the yield
    #: (None: not a constraint)
    q_null_max: float | None = None
    #: q_null_max not given in the file: the study's q_null_lpm requirement applies (see
    #: :func:`explorer.analysis.robust.tolerances.study_tolerances`)
    q_null_from_requirements: bool = True

    def get(self, parameter: str) -> Tolerance | None:
        for t in self.items:
            if t.parameter == parameter:
                return t if t.value > 0 else None
        return None

    def for_bender(self, name: str, parameter: str) -> Tolerance | None:
        for b, t in self.bender_overrides:
            if b == name and t.parameter == parameter:
                return t if t.value > 0 else None
        return self.get(parameter)

    @property
    def active(self) -> tuple[str, ...]:
        """Names of the inputs that vary (in :data:`PARAMETERS` order)."""
        names = {t.parameter for t in self.items if t.value > 0} | {
            t.parameter for _, t in self.bender_overrides if t.value > 0
        }
        return tuple(p for p in PARAMETERS if p in names)

    def without(self, parameter: str) -> Tolerances:
        """These tolerances with ``parameter`` held at nominal (its samples left untouched for the others)."""
        items = tuple(
            dataclasses.replace(t, value=0.0) if t.parameter == parameter else t for t in self.items
        )
        over = tuple(
            (b, dataclasses.replace(t, value=0.0) if t.parameter == parameter else t)
            for b, t in self.bender_overrides
        )
        return dataclasses.replace(self, items=items, bender_overrides=over)

    @property
    def n_samples(self) -> int:
        """Samples actually drawn: Sobol' needs a power of two (rounded up)."""
        if self.method == "sobol":
            return 1 << max(0, int(math.ceil(math.log2(max(1, self.samples)))))
        return int(self.samples)


_SECTION_KEYS = (
    "samples",
    "method",
    "seed",
    "fail_safe_factor",
    "enabled",
    "q_null_max",
    "benders",
    *PARAMETERS,
)


def _err(msg):
    return StudyError(msg)


def _parse_one(param: str, value, here: str) -> Tolerance:
    unit = PARAMETERS[param][0]
    if not isinstance(value, dict) or len(value) != 1:
        raise _err(
            f'{here}: {value!r}; write one of {{sd = "2 um"}}, {{plus_minus = "3 um"}}, '
            f"{{rel_sd = 0.03}}, {{rel_plus_minus = 0.05}}"
        )
    ((kind, v),) = value.items()
    if kind not in KINDS:
        raise _err(f"{here}: unknown distribution {kind!r}{nearest(kind, KINDS)}")
    relative_only = param in BENDER_PARAMETERS or param in ("A_r0", "discharge_coefficient")
    absolute_only = param in ("d", "x0")
    if relative_only and not kind.startswith("rel_"):
        raise _err(f"{here}: {kind!r} is not allowed for {param}; use rel_sd or rel_plus_minus (a fraction)")
    if absolute_only and kind.startswith("rel_"):
        raise _err(f"{here}: {kind!r} is not allowed for {param}; use sd or plus_minus with a unit")
    if kind.startswith("rel_"):
        if not isinstance(v, (int, float)) or isinstance(v, bool) or not 0 <= v < 1:
            raise _err(f"{here}.{kind}: {v!r} must be a fraction in [0, 1)")
        val = float(v)
    else:
        val = parse_quantity(v, unit, f"{here}.{kind}")
        if not val >= 0:
            raise _err(f"{here}.{kind}: {v!r} must be >= 0")
    return Tolerance(param, kind, val, "study file")


def parse_tolerances(table, where: str, bender_names=None) -> Tolerances:
    """The ``[tolerances]`` table: ``d = {sd = "2 um"}``, ``x0 = {plus_minus = "3 um"}``,
    ``A_r0 = {rel_sd = 0.03}``, …, ``samples``, ``method`` ("sobol" | "lhs"), ``seed``,
    ``fail_safe_factor``, ``enabled`` and ``[tolerances.benders.<name>]`` overrides of L_max,
    F_b_max, k_rb. Keys not given keep their defaults (:data:`DEFAULT_TOLERANCES`)."""
    if not isinstance(table, dict):
        raise _err(f"{where} [tolerances] must be a table")
    tol = Tolerances()
    items = {t.parameter: t for t in tol.items}
    kw: dict = {}
    over = []
    for key, value in table.items():
        here = f"{where} [tolerances].{key}"
        if key in PARAMETERS:
            items[key] = _parse_one(key, value, here)
        elif key == "samples":
            if not isinstance(value, int) or isinstance(value, bool) or not 16 <= value <= 1 << 20:
                raise _err(f"{here}: {value!r} must be a whole number from 16 to {1 << 20}")
            kw[key] = value
        elif key == "method":
            if value not in METHODS:
                raise _err(f"{here}: {value!r} is not allowed; choose 'sobol' or 'lhs'")
            kw[key] = value
        elif key == "seed":
            if not isinstance(value, int) or isinstance(value, bool) or value < 0:
                raise _err(f"{here}: {value!r} must be a whole number >= 0")
            kw[key] = value
        elif key == "fail_safe_factor":
            if not isinstance(value, (int, float)) or isinstance(value, bool) or value < 1:
                raise _err(f"{here}: {value!r} must be a number >= 1")
            kw[key] = float(value)
        elif key == "enabled":
            if not isinstance(value, bool):
                raise _err(f"{here}: {value!r} must be true or false")
            kw[key] = value
        elif key == "q_null_max":
            kw["q_null_from_requirements"] = False
            if value is False:
                kw[key] = None
            else:
                v = parse_quantity(value, "m^3/s", here)
                if not v > 0:
                    raise _err(f"{here}: {value!r} must be > 0 (or false: no null-leakage check)")
                kw[key] = v
        elif key == "benders":
            if not isinstance(value, dict):
                raise _err(f"{here}: write [tolerances.benders.<name>] tables")
            for name, sub in value.items():
                if bender_names is not None and name not in bender_names:
                    raise _err(f"{here}: unknown bender {name!r}; known: {', '.join(bender_names)}")
                if not isinstance(sub, dict):
                    raise _err(f"{here}.{name}: must be a table of L_max, F_b_max, k_rb")
                for p, v in sub.items():
                    if p not in BENDER_PARAMETERS:
                        raise _err(f"{here}.{name}: unknown key {p!r}{nearest(p, BENDER_PARAMETERS)}")
                    over.append((name, _parse_one(p, v, f"{here}.{name}.{p}")))
        else:
            raise _err(f"{where} [tolerances]: unknown key {key!r}{nearest(key, _SECTION_KEYS)}")
    return dataclasses.replace(
        tol, items=tuple(items[p] for p in PARAMETERS if p in items), bender_overrides=tuple(over), **kw
    )


def _dump_one(t: Tolerance):
    if t.relative:
        return {t.kind: t.value}
    return {t.kind: format_quantity(t.value, PARAMETERS[t.parameter][0])}


def tolerances_to_dict(tol: Tolerances) -> dict:
    """The resolved form :func:`parse_tolerances` reads back."""
    out: dict = {t.parameter: _dump_one(t) for t in tol.items}
    out.update(
        samples=tol.samples,
        method=tol.method,
        seed=tol.seed,
        fail_safe_factor=tol.fail_safe_factor,
        enabled=tol.enabled,
    )
    if not tol.q_null_from_requirements:
        out["q_null_max"] = False if tol.q_null_max is None else format_quantity(tol.q_null_max, "m^3/s")
    if tol.bender_overrides:
        b: dict = {}
        for name, t in tol.bender_overrides:
            b.setdefault(name, {})[t.parameter] = _dump_one(t)
        out["benders"] = b
    return out


def _schema() -> dict:
    dist = {
        "type": "object",
        "maxProperties": 1,
        "additionalProperties": False,
        "properties": {
            k: (
                {"type": "number", "minimum": 0, "exclusiveMaximum": 1}
                if k.startswith("rel_")
                else {"type": "string"}
            )
            for k in KINDS
        },
    }
    props = {p: {**dist, "description": PARAMETERS[p][1]} for p in PARAMETERS}
    props.update(
        {
            "samples": {"type": "integer", "minimum": 16, "maximum": 1 << 20, "default": 1024},
            "method": {"enum": list(METHODS), "default": "sobol"},
            "seed": {"type": "integer", "minimum": 0},
            "fail_safe_factor": {"type": "number", "minimum": 1, "default": 1.0},
            "enabled": {"type": "boolean", "default": True},
            "q_null_max": {
                "oneOf": [{"type": "string"}, {"const": False}],
                "description": "null leakage per valve after motion as a yield constraint",
            },
            "benders": {
                "type": "object",
                "additionalProperties": {
                    "type": "object",
                    "additionalProperties": False,
                    "properties": {p: dist for p in BENDER_PARAMETERS},
                },
            },
        }
    )
    return {"type": "object", "title": "[tolerances]", "additionalProperties": False, "properties": props}


def _check(study, where: str) -> None:
    names = study.catalog.names
    for name, _ in study.tolerances.bender_overrides:
        if name not in names:
            raise StudyError(
                f"{where} [tolerances].benders: unknown bender {name!r}; known: {', '.join(names)}"
            )


SECTION = Section(
    "tolerances",
    lambda t, ctx: parse_tolerances(t, ctx.where),
    Tolerances,
    tolerances_to_dict,
    _schema,
    _check,
)
