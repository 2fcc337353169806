"""Input dataclasses of the design model: main stage, operating point, oil, ring bender.

Every field is SI (m, Pa, kg, s, rad, N). A field's ``metadata`` carries

* ``unit``: the SI unit of the stored value, as pint spells it; a study file may give
  the value in any unit of the same dimension (``"7 mm"``, ``"210 bar"``);
* ``symbol``: the paper's symbol;
* ``doc``: meaning, source of the default.

The study loader (:mod:`explorer.inputs.study`) reads these metadata to parse and check a
section, so adding a field here adds a study key. Defaults are the values of
Tamburrano et al., Energies 2020, 13, 2267 (Tables 1, 2, 4) unless ``doc`` says otherwise.

References
----------
.. [1] P. Tamburrano, A. R. Plummer, P. De Palma, E. Distaso, R. Amirante, "A Novel
   Servovalve Pilot Stage Actuated by a Piezo-Electric Ring Bender (Part II): Design
   Model and Full Simulation", Energies 13(9) 2267, 2020. doi:10.3390/en13092267
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

__all__ = [
    "quantity",
    "MainStage",
    "OperatingPoint",
    "Oil",
    "Bender",
]


def quantity(default, unit: str, symbol: str, doc: str, **kw):
    """A dataclass field holding an SI quantity (see module docstring)."""
    return field(default=default, metadata={"unit": unit, "symbol": symbol, "doc": doc, **kw})


@dataclass(frozen=True)
class MainStage:
    """The four-way main spool (Section 3.1 of [1])."""

    spool_diameter: float = quantity(7e-3, "m", "D_s", "spool diameter (Table 2)")
    spool_end_area: float | None = quantity(
        None,
        "m^2",
        "A_s",
        "spool end area; default pi*D_s^2/4 unrounded (the paper prints 38.5 mm^2, but "
        "Table 3 follows to its printed digits only from 38.4845 mm^2)",
    )
    slot_width: float = quantity(10e-3, "m", "b", "metering slot width, eq (3) (Table 2)")
    max_stroke: float = quantity(1e-3, "m", "X_max", "spool stroke (Table 2)")
    max_velocity: float = quantity(0.25, "m/s", "v_max", "spool velocity the design must reach (Table 2)")
    mass: float = quantity(0.020, "kg", "M", "spool mass, eq (1) (Table 4)")
    damping: float = quantity(10.0, "N*s/m", "C", "viscous damping of the spool, eq (1) (Table 4)")
    radial_clearance: float = quantity(3e-6, "m", "c", "radial clearance; leakage area b*c, eq (4) (Table 4)")
    flow_angle: float = quantity(
        math.radians(69.0), "rad", "theta", "jet angle of the flow force, eq (2) (Table 2)"
    )
    dead_volume: float | None = quantity(
        None, "m^3", "V_dead", "spool-end dead volume, eq (7); default A_s*X_max (38.5 mm^3)"
    )

    @property
    def A_s(self) -> float:
        """Spool end area [m^2]."""
        if self.spool_end_area is not None:
            return self.spool_end_area
        return math.pi * self.spool_diameter**2 / 4.0

    @property
    def V_dead(self) -> float:
        """Spool-end dead volume [m^3], eq (7)."""
        return self.dead_volume if self.dead_volume is not None else self.A_s * self.max_stroke


@dataclass(frozen=True)
class OperatingPoint:
    """Supply and tank pressure. Absolute pressures [Pa] (only differences enter the
    simplified model; the oil model of the full one needs absolute values)."""

    supply_pressure: float = quantity(210e5, "Pa", "p_P", "supply pressure (Table 2)")
    tank_pressure: float = quantity(1e5, "Pa", "p_T", "tank pressure (Table 2)")


@dataclass(frozen=True)
class Oil:
    """Hydraulic oil: ISO VG 32 at 50 degC in [1]."""

    density: float = quantity(851.0, "kg/m^3", "rho_0", "density at p_0 (Table 2)")
    discharge_coefficient: float = quantity(
        0.7, "", "C_D", "discharge coefficient of every orifice (Table 2)"
    )
    bulk_modulus: float = quantity(
        1.5e9,
        "Pa",
        "E_0",
        "pure-oil bulk modulus, eqs (8), (13); not printed in [1]. 1.5 GPa: the isothermal "
        "tangent bulk modulus of a mineral ISO VG 32 oil near 50 degC and 100-200 bar lies at "
        "1.4-1.7 GPa; report sensitivity",
    )
    air_fraction: float = quantity(
        0.005, "", "epsilon", "entrained-air volume fraction at p_0, eqs (8), (13) (Table 4)"
    )
    polytropic_index: float = quantity(
        1.4,
        "",
        "gamma",
        "polytropic index of the entrained air, eqs (8), (13); not printed in [1]. 1.4: "
        "adiabatic air, the default of Simscape's entrained-air fluid model used by the paper",
    )
    reference_pressure: float = quantity(
        101325.0, "Pa", "p_0", "atmospheric pressure at which epsilon is given"
    )
    kinematic_viscosity: float = quantity(
        21e-6,
        "m^2/s",
        "nu",
        "kinematic viscosity, for the laminar region of the orifice laws only; ISO VG 32 is "
        "32 cSt at 40 degC and about 21 cSt at 50 degC",
    )


@dataclass(frozen=True)
class Bender:
    """A piezoelectric ring bender (Table 1 of [1]; Noliac CMBR series)."""

    name: str
    L_max: float = quantity(0.0, "m", "L_max", "free stroke")
    F_b_max: float = quantity(0.0, "N", "F_b,max", "blocking force")
    k_rb: float = quantity(0.0, "N/m", "k_rb", "stiffness, the catalog's own value")
    outer_diameter: float = quantity(math.nan, "m", "OD", "outer diameter")
    inner_diameter: float = quantity(math.nan, "m", "ID", "inner diameter")
    height: float = quantity(math.nan, "m", "h", "height")
    V_max: float = quantity(100.0, "V", "V_max", "largest drive voltage")

    @property
    def K_dv(self) -> float:
        """Force per volt [N/V], eq (23): K_d,v = F_b,max / V_max."""
        return self.F_b_max / self.V_max

    def with_(self, **kw) -> Bender:
        return replace(self, **kw)
