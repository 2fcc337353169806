"""The paper's selected design as a ready transient system (for tests, benchmarks, examples).

Tamburrano et al., Energies 2020, 13, 2267, Tables 2-4: A_r0 = 0.1 mm^2, d = 1 mm, CMBR08
(L_max = 115 um, F_b,max = 39 N, k_rb = 0.34 N/um), x0 = 0.05793 mm, x_max = 0.05406 mm
(Table 3), main stage and oil of Table 2/4 (the defaults of :mod:`explorer.physics.params`).
"""

from __future__ import annotations

import types

from explorer.physics.params import Bender, MainStage, Oil, OperatingPoint
from explorer.physics.transient.system import TransientSystem, system_from_study

__all__ = ["CMBR08", "PAPER_DESIGN", "paper_study", "paper_system"]

#: CMBR08 of Table 1 with the catalog stiffness 0.34 N/um (text and Table 4)
CMBR08 = Bender(
    "CMBR08",
    L_max=115e-6,
    F_b_max=39.0,
    k_rb=340000.0,
    outer_diameter=40e-3,
    inner_diameter=8e-3,
    height=1.25e-3,
)

#: the paper's design (Table 3), SI
PAPER_DESIGN = {"A_r0": 1e-7, "d": 1e-3, "x0": 5.793e-5, "x_max": 5.406e-5}


def paper_study(**sections) -> types.SimpleNamespace:
    """A stand-in study with the paper's main stage, operating point and oil; pass
    ``pilot=Pilot(...)`` etc. to set the transient sections."""
    ns = types.SimpleNamespace(main_stage=MainStage(), operating_point=OperatingPoint(), oil=Oil())
    for k, v in sections.items():
        setattr(ns, k, v)
    return ns


def paper_system(**overrides) -> TransientSystem:
    """The paper's design in the paper's study; ``overrides`` as :meth:`TransientSystem.with_`
    (``controller__filter_coefficient=100.0``, ``oil__bulk_modulus=1.2e9``, ...)."""
    system = system_from_study(paper_study(), bender=CMBR08, **PAPER_DESIGN)
    return system.with_(**overrides) if overrides else system
