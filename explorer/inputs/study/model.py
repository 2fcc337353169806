"""The model's parameter sections, each parsed from its dataclass's field metadata (unit,
choices, doc), so a field added to the dataclass is a study key:

    [main_stage], [operating_point], [oil]   explorer.physics.params
    [constraints]                            explorer.physics.constraints.Constraints
    [pilot], [amplifier], [controller], [solver]   explorer.physics.transient.model_params (the full model)
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from explorer.core.errors import StudyError, StudyWarning
from explorer.inputs.study._section import dataclass_section
from explorer.physics.constraints import Constraints
from explorer.physics.params import MainStage, Oil, OperatingPoint
from explorer.physics.transient.model_params import Amplifier, Controller, Pilot, Solver

__all__ = [
    "MAIN_STAGE",
    "OPERATING_POINT",
    "OIL",
    "CONSTRAINTS",
    "PILOT",
    "AMPLIFIER",
    "CONTROLLER",
    "SOLVER",
    "SECTION_CLASSES",
    "PLAUSIBLE",
]

#: (section, key) -> (low, high, display unit, factor SI -> display): a value outside is allowed but
#: far from any servovalve pilot stage's main stage, so loading the study warns in one line
#: (a unit typed wrong, "7 furlongs" for "7 mm", would otherwise run to "no feasible design")
PLAUSIBLE = {
    ("main_stage", "spool_diameter"): (1e-3, 0.1, "mm", 1e3),
    ("main_stage", "slot_width"): (0.5e-3, 0.3, "mm", 1e3),
    ("main_stage", "max_stroke"): (0.05e-3, 20e-3, "mm", 1e3),
    ("main_stage", "max_velocity"): (1e-3, 10.0, "m/s", 1.0),
    ("main_stage", "mass"): (0.5e-3, 5.0, "g", 1e3),
    ("main_stage", "damping"): (0.0, 1000.0, "N·s/m", 1.0),
    ("main_stage", "radial_clearance"): (0.1e-6, 100e-6, "µm", 1e6),
    ("operating_point", "supply_pressure"): (1e5, 1000e5, "bar", 1e-5),
    ("operating_point", "tank_pressure"): (0.0, 100e5, "bar", 1e-5),
    ("oil", "density"): (500.0, 2000.0, "kg/m³", 1.0),
}


def _warn_implausible(study, where: str) -> None:
    """One :class:`StudyWarning` line per value far outside :data:`PLAUSIBLE`, naming the value."""
    for (sec, key), (lo, hi, unit, f) in PLAUSIBLE.items():
        v = getattr(getattr(study, sec), key, None)
        if v is None or lo <= v <= hi:
            continue
        warnings.warn(
            f"{where} [{sec}].{key} = {v * f:.3g} {unit} is far outside the usual "
            f"{lo * f:g}-{hi * f:g} {unit}: check its unit",
            StudyWarning,
            stacklevel=2,
        )


def _check_pilot(study, where: str) -> None:
    """The hysteresis remnant of eq (24) the simplified model takes from ``[pilot]`` must be a
    number: Bouc-Wen coefficients that make eq (24) diverge would give null leakages of no value
    (a JSON null in every output) for every design."""
    if not study.pilot.hysteresis:
        return
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        rem = study.stage().remnant_voltage
    if not math.isfinite(rem):
        pl = study.pilot
        raise StudyError(
            f"{where} [pilot]: the hysteresis remnant of eq (24) diverges with bw_alpha = {pl.bw_alpha:.3g}, "
            f"bw_dv = {pl.bw_dv:.3g}, bw_beta = {pl.bw_beta:.3g} 1/V, bw_delta = {pl.bw_delta:.3g} 1/V "
            "(the paper's coefficients are of order 0.01 1/V); give smaller coefficients or hysteresis = false"
        )


def _check_model(study, where: str) -> None:
    """The model sections' cross-field checks, once the study is built."""
    op = study.operating_point
    if not op.supply_pressure > op.tank_pressure:
        raise StudyError(f"{where} [operating_point]: supply_pressure must exceed tank_pressure")
    oil = study.oil
    if not 0 < oil.discharge_coefficient <= 1:
        raise StudyError(
            f"{where} [oil].discharge_coefficient: {oil.discharge_coefficient} must be in (0, 1]"
        )
    if oil.density <= 0:
        raise StudyError(f"{where} [oil].density: must be > 0")
    if not 0 <= oil.air_fraction < 1:
        raise StudyError(f"{where} [oil].air_fraction: {oil.air_fraction} must be in [0, 1)")
    ms = study.main_stage
    for name in ("spool_diameter", "slot_width", "max_stroke", "max_velocity"):
        if getattr(ms, name) <= 0:
            raise StudyError(f"{where} [main_stage].{name}: must be > 0")
    if not 0 <= ms.flow_angle < math.pi / 2:
        raise StudyError(f"{where} [main_stage].flow_angle: must be in [0, 90) deg")
    if study.constraints.fail_safe_factor < 1:
        raise StudyError(
            f"{where} [constraints].fail_safe_factor: {study.constraints.fail_safe_factor} must be "
            f">= 1 (below 1 the valve opens with no voltage)"
        )
    _warn_implausible(study, where)


#: the cross-field checks of the four sections run once, in this order, with the main stage
MAIN_STAGE = dataclass_section("main_stage", MainStage, check=_check_model)
OPERATING_POINT = dataclass_section("operating_point", OperatingPoint)
OIL = dataclass_section("oil", Oil)
CONSTRAINTS = dataclass_section("constraints", Constraints)
PILOT = dataclass_section("pilot", Pilot, check=_check_pilot)
AMPLIFIER = dataclass_section("amplifier", Amplifier)
CONTROLLER = dataclass_section("controller", Controller)
SOLVER = dataclass_section("solver", Solver)

#: dataclass-backed sections: name -> class
SECTION_CLASSES: dict[str, type] = {
    "main_stage": MainStage,
    "operating_point": OperatingPoint,
    "oil": Oil,
    "constraints": Constraints,
    "pilot": Pilot,
    "amplifier": Amplifier,
    "controller": Controller,
    "solver": Solver,
}
