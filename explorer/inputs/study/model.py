"""The model's parameter sections, each parsed from its dataclass's field metadata (unit,
choices, doc), so a field added to the dataclass is a study key:

    [main_stage], [operating_point], [oil]   explorer.physics.params
    [constraints]                            explorer.physics.constraints.Constraints
    [pilot], [amplifier], [controller], [solver]   explorer.physics.transient.model_params (the full model)
"""

from __future__ import annotations

import math

from explorer.core.errors import StudyError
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
]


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


#: the cross-field checks of the four sections run once, in this order, with the main stage
MAIN_STAGE = dataclass_section("main_stage", MainStage, check=_check_model)
OPERATING_POINT = dataclass_section("operating_point", OperatingPoint)
OIL = dataclass_section("oil", Oil)
CONSTRAINTS = dataclass_section("constraints", Constraints)
PILOT = dataclass_section("pilot", Pilot)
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
