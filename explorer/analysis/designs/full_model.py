"""One design of a study as a full-model system: the design, its simplified-model record and the
:class:`explorer.physics.transient.TransientSystem` whose piezo-valve upper stops are the design's x_max
(eq 29). Everything that simulates one chosen design (``explorer simulate``, the datasheet, the
calibration, the tuning) starts here.
"""

from __future__ import annotations

from explorer.analysis.designs.point import Design, evaluate, make_design
from explorer.core.errors import StudyError
from explorer.physics.transient import system_from_study

__all__ = ["design_system"]


def design_system(study, design):
    """``(Design, simplified record, full-model system)`` of one design of ``study``.

    ``design`` is a :class:`explorer.analysis.designs.point.Design` or a dict of :func:`make_design` arguments
    (SI floats or unit strings, a bender name). Raises StudyError when the design has no
    operating point (p_r <= p_T: no x_max for the valve's upper stop).
    """
    des = design if isinstance(design, Design) else make_design(study, **design)
    rec = evaluate(study, A_r0=des.A_r0, d=des.d, bender=des.bender, x0=des.x0)
    if rec["x_max_mm"] is None:
        a_min = study.stage().A_r0_min
        raise StudyError(
            f"A_r0 = {des.A_r0 * 1e6:.6g} mm^2 has no operating point (p_r <= p_T): no x_max for "
            "the valve's upper stop; "
            + (
                f"use A_r0 > {a_min * 1e6:.4g} mm^2"
                if a_min == a_min  # NaN: no A_r0 has one with this main stage
                else "no A_r0 has one: the main stage needs more pressure than p_S - p_T"
            )
        )
    system = system_from_study(
        study, A_r0=des.A_r0, d=des.d, bender=des.bender, x0=des.x0, x_max=rec["x_max_mm"] * 1e-3
    )
    return des, rec, system
