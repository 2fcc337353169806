"""Parameters of the full model that the paper leaves open, with plausible ranges.

Each :class:`Unknown` names one field of :class:`explorer.physics.transient.system.TransientSystem`
(``"section.field"``), an SI range ``[low, high]`` that the physics and the literature allow,
the space it is sampled or fitted in (``"lin"`` or ``"log"``) and, in ``source``, why that
range. :data:`DEFAULT_UNKNOWNS` are the ones that move the dynamic predictions:
the derivative-filter coefficient, the Bouc-Wen coefficients, the amplifier's damping and
natural frequency, the oil's bulk modulus and its entrained air. The nominal value of each
is the model's default (see :mod:`explorer.physics.transient.model_params`, :mod:`explorer.physics.params`), which
lies inside its range.

Used by :mod:`explorer.analysis.control.bands` (the band of every metric over a sample of the ranges)
and by calibration (fitting them to a measurement).

References
----------
.. [1] P. Tamburrano et al., Energies 13(9) 2267, 2020. doi:10.3390/en13092267
.. [2] K. J. Astrom, T. Hagglund, "Advanced PID Control", ISA 2006, Sect. 3.4: the
   derivative filter T_d/N with N = 2...20.
.. [3] PI (Physik Instrumente), "Piezo tutorial: displacement, hysteresis, creep": the
   open-loop hysteresis of a piezo actuator "widens to a maximum of 10 % to 15 % under
   large-signal conditions" and is a few per cent at small signals.
.. [4] H. E. Merritt, "Hydraulic Control Systems", Wiley 1967, Ch. 2: the bulk modulus of
   petroleum oils (isothermal below adiabatic, rising with pressure) and the entrained air
   that lowers the effective value. The ranges below are this tool's judgement from it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

__all__ = [
    "Unknown",
    "DEFAULT_UNKNOWNS",
    "COMPENSATION_UNKNOWNS",
    "apply_unknowns",
    "compensation_unknowns",
    "nominal_values",
    "unknown_by_name",
]


@dataclass(frozen=True)
class Unknown:
    """One open parameter of the full model.

    name: short key (``"filter_coefficient"``); field: ``"section.field"`` of
    TransientSystem; low, high: SI range; unit: SI unit ("" dimensionless); scale: "lin" or
    "log", the space it is sampled or fitted in; source: physical reason and reference.
    """

    name: str
    field: str
    low: float
    high: float
    unit: str
    scale: str = "lin"
    source: str = ""
    #: "" the range is the field's value; "factor": a multiplier of the design's nominal value
    #: (nominal 1); "offset": added to it (nominal 0). The section "design" names a field of the
    #: system itself (x0)
    relative: str = ""

    def __post_init__(self):
        if self.scale not in ("lin", "log"):
            raise ValueError(f"Unknown {self.name}: scale = {self.scale!r}, allowed 'lin' or 'log'")
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low < self.high):
            raise ValueError(f"Unknown {self.name}: needs finite low < high, got [{self.low}, {self.high}]")
        if self.scale == "log" and self.low <= 0:
            raise ValueError(f"Unknown {self.name}: a log range needs low > 0, got {self.low}")
        if self.relative not in ("", "factor", "offset"):
            raise ValueError(
                f"Unknown {self.name}: relative = {self.relative!r}, allowed '', 'factor', 'offset'"
            )
        if "." not in self.field:
            raise ValueError(f"Unknown {self.name}: field = {self.field!r} must be 'section.field'")

    @property
    def section(self) -> str:
        return self.field.split(".", 1)[0]

    @property
    def attribute(self) -> str:
        return self.field.split(".", 1)[1]

    def from_unit(self, u: float) -> float:
        """Value [SI] at the fraction u in [0, 1] of the range, in its scale."""
        if self.scale == "log":
            return math.exp(math.log(self.low) + u * (math.log(self.high) - math.log(self.low)))
        return self.low + u * (self.high - self.low)

    def to_unit(self, value: float) -> float:
        """Fraction in [0, 1] of the range (in its scale) at ``value`` [SI]."""
        if self.scale == "log":
            return (math.log(value) - math.log(self.low)) / (math.log(self.high) - math.log(self.low))
        return (value - self.low) / (self.high - self.low)


DEFAULT_UNKNOWNS: tuple[Unknown, ...] = (
    Unknown(
        "filter_coefficient",
        "controller.filter_coefficient",
        1500.0,
        15000.0,
        "1/s",
        "log",
        "derivative filter K_D s N/(s + N) of the PID, eq (25); not printed in [1]. Astrom-Hagglund's "
        "filter T_d/N with N = 2...20 [2] on the paper's T_d = K_D/K_p = 1.33 ms gives 1500-15000 1/s "
        "(nominal 7500 = N 10). Below 1500 1/s the printed K_D acts as extra proportional gain at the "
        "loop's crossover (~500 rad/s), not as damping",
    ),
    Unknown(
        "bw_dv",
        "pilot.bw_dv",
        0.12,
        0.29,
        "",
        "lin",
        "Bouc-Wen amplitude alpha*d_v (alpha = 1), eq (24); not printed in [1]. With beta = delta = "
        "0.012 1/V, 0.12 gives a hysteresis gap of about 5 % of a 0-100 V stroke, 0.24 (nominal) "
        "10.5 %, 0.29 12.5 %: the small- to large-signal gap of piezo actuators [3]. Above 0.29 the "
        "remnant after the return to 0 V exceeds the fail-safe pre-compression's 20 % margin "
        "(eq 34) and lifts the valve at null",
    ),
    Unknown(
        "bw_beta",
        "pilot.bw_beta",
        0.006,
        0.024,
        "1/V",
        "log",
        "Bouc-Wen coefficient beta, eq (24); not printed in [1]. Half to twice the nominal 0.012 1/V: "
        "beta + delta sets the saturation of the hysteresis state n = alpha d_v/(beta + delta), 5-20 V "
        "at the nominal amplitude, the span over which a 10-15 % gap [3] forms over a 100 V stroke",
    ),
    Unknown(
        "bw_delta",
        "pilot.bw_delta",
        0.006,
        0.024,
        "1/V",
        "log",
        "Bouc-Wen coefficient delta, eq (24); not printed in [1]. Same range as beta: beta = delta "
        "is the symmetric choice and there is no evidence in [1] for another loop shape",
    ),
    Unknown(
        "xi",
        "amplifier.xi",
        1.4,
        1.6,
        "",
        "lin",
        "damping ratio of the amplifier's second-order model, eq (21); [1] prints 1.5 (Table 4), a "
        "second-order fit of an amplifier driving a capacitive load, to two digits. +-0.1, one unit of "
        "the last printed digit: a printed value is known to its rounding and the fit's accuracy, not "
        "better; the bender's capacitance, the amplifier's load, also drifts with temperature and "
        "drive amplitude [3]. A judgement, not a measurement",
    ),
    Unknown(
        "omega_n",
        "amplifier.omega_n",
        1300.0,
        1500.0,
        "rad/s",
        "lin",
        "natural frequency of the amplifier's second-order model, eq (21); [1] prints 1400 rad/s "
        "(Table 4), a fit like xi. +-100 rad/s (7 %), one unit of the second printed digit, as for xi",
    ),
    Unknown(
        "bulk_modulus",
        "oil.bulk_modulus",
        1.4e9,
        1.8e9,
        "Pa",
        "lin",
        "pure-oil bulk modulus E0, eqs (8), (13); not printed in [1]. 1.4 GPa (isothermal, low "
        "pressure) to 1.8 GPa (adiabatic, 200 bar) for a mineral ISO VG 32 oil near 50 degC [4]",
    ),
    Unknown(
        "air_fraction",
        "oil.air_fraction",
        0.001,
        0.01,
        "",
        "log",
        "entrained-air volume fraction at p_0, eqs (8), (13); [1] prints 0.005 (its simulation's "
        "choice, not a measurement of the rig). 0.1-1 % is the range of entrained air in a "
        "working hydraulic circuit [4]",
    ),
)


#: the compensation's sensitivity to the parts: added to the bands' unknowns of a design whose
#: controller compensates the dead band ('+dbc', :func:`compensation_unknowns`). The offset is set
#: up for the nominal bender and x0 (apply_unknowns freezes it there); the real part differs by
#: the [tolerances] defaults: k_rb one standard deviation (10 %) either way, x0 +-3 um.
COMPENSATION_UNKNOWNS: tuple[Unknown, ...] = (
    Unknown(
        "k_rb_factor",
        "bender.k_rb",
        0.9,
        1.1,
        "",
        "lin",
        "bender stiffness k_rb against the catalog value the dead-band compensation is computed "
        "from, eq (17): +-10 %, one standard deviation of the [tolerances] default (rel_sd 0.10); a "
        "stiffer bender widens the dead band the offset was set for, a softer one narrows it",
        relative="factor",
    ),
    Unknown(
        "x0_offset",
        "design.x0",
        -3e-6,
        3e-6,
        "m",
        "lin",
        "pre-compression x0 against its nominal value, eq (17): +-3 um, the [tolerances] default; "
        "k_rb x0 is the dead band's largest term (the paper's design: 8.5 V of dead band, 1 um of x0 "
        "is 0.3 V of it)",
        relative="offset",
    ),
)


def compensation_unknowns(system) -> tuple[Unknown, ...]:
    """:data:`COMPENSATION_UNKNOWNS` if ``system``'s controller compensates the dead band, else ()."""
    return COMPENSATION_UNKNOWNS if getattr(system.controller, "compensated", False) else ()


def _current(system, u: Unknown) -> float:
    owner = system if u.section == "design" else getattr(system, u.section)
    return float(getattr(owner, u.attribute))


def unknown_by_name(name: str, unknowns=DEFAULT_UNKNOWNS) -> Unknown:
    """The Unknown called ``name``; ValueError naming the allowed ones otherwise."""
    for u in unknowns:
        if u.name == name:
            return u
    raise ValueError(f"unknown parameter {name!r}; allowed: {', '.join(u.name for u in unknowns)}")


def apply_unknowns(system, values: Mapping[str, float], unknowns=DEFAULT_UNKNOWNS):
    """Copy of ``system`` (a TransientSystem) with the unknowns set to ``values`` (keyed by
    Unknown.name, SI). Names not in ``unknowns`` raise ValueError; unknowns not in
    ``values`` keep the system's value."""
    by_name = {u.name: u for u in unknowns}
    kw = {}
    if values and hasattr(system, "with_frozen_compensation"):
        # a dead-band compensation keeps the offset set up for the nominal design
        system = system.with_frozen_compensation()
    for name, value in values.items():
        if name not in by_name:
            raise ValueError(f"unknown parameter {name!r}; allowed: {', '.join(by_name)}")
        u = by_name[name]
        v = float(value)
        if u.relative == "factor":
            v *= _current(system, u)
        elif u.relative == "offset":
            v += _current(system, u)
        kw[u.attribute if u.section == "design" else f"{u.section}__{u.attribute}"] = v
    return system.with_(**kw) if kw else system


def nominal_values(system, unknowns=DEFAULT_UNKNOWNS) -> dict[str, float]:
    """``{Unknown.name: value [SI]}`` of ``system`` as it stands (its nominal point)."""
    rel = {"factor": 1.0, "offset": 0.0}
    return {u.name: rel[u.relative] if u.relative else _current(system, u) for u in unknowns}
