"""Internal-leakage bench of the full model, in the manner of ISO 10770-1: the total quiescent
flow from P to T with the spool held at a set of positions, ports A and B blocked.

Two parts (SI, m^3/s):

* the pilot stage: both piezo-valves, q_v,l + q_v,r of eq (14), from the full model held at
  the position (:func:`explorer.physics.transient.flowcurve.hold_test`); in the steady hold this is
  also what the fixed orifices draw from supply, eq (11);
* the main stage: the clearance leakage of its lands, :func:`main_stage_leakage`.

The paper's model has a leakage area b*c only at null (eq 4) and no blocked ports; the
main-stage leakage off null is this module's addition, stated here. With A and B blocked
there are two leakage paths P -> A -> T and P -> B -> T, each through two metering lands in
series. At null all four lands are at zero overlap and each has the area b*c of eq (4):
each path is eq (5) with A_r,s = b*c and the pressure drop split over its two lands,
Q_path = C_D b c sqrt((p_P - p_T)/rho0). Off null by X one land of each path is open and the
other covered by an overlap |X|: that covered land carries the whole pressure drop through
the radial clearance c as plane Poiseuille flow over a length |X| (slot of width b),
Q_path = b c^3 (p_P - p_T)/(12 mu |X|), mu = rho0*nu (Merritt, Hydraulic Control Systems,
1967, Sect. 3.4, clearance leakage of a spool valve). The leakage of each path is the smaller
of the two, so it peaks at null and falls as 1/|X| once the overlap exceeds a few
clearances (about 6 um for the paper's valve).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["main_stage_leakage", "quiescent_flow", "HOLD_WINDOW"]

#: the last part of each hold averaged for the quiescent flow [s]: 10 ms, longer than the
#: period of the hunting of the error split at a held set point (about 3.6 ms)
HOLD_WINDOW = 10e-3


def main_stage_leakage(X, system) -> np.ndarray:
    """Main-stage clearance leakage P -> T [m^3/s] at spool position X [m], A and B blocked:
    2 * min(C_D b c sqrt((p_P - p_T)/rho0), b c^3 (p_P - p_T)/(12 mu |X|)), eqs (4)-(5) at
    null and plane Poiseuille flow through the covered land off null (module docstring)."""
    X = np.abs(np.asarray(X, dtype=float))
    ms, op, oil = system.main_stage, system.operating_point, system.oil
    b, c = ms.slot_width, ms.radial_clearance
    dp = op.supply_pressure - op.tank_pressure
    orifice = oil.discharge_coefficient * b * c * math.sqrt(dp / oil.density)
    mu = oil.density * oil.kinematic_viscosity
    with np.errstate(divide="ignore"):
        slot = np.where(X > 0, b * c**3 * dp / (12.0 * mu * np.where(X > 0, X, 1.0)), np.inf)
    return 2.0 * np.minimum(orifice, slot)


def quiescent_flow(t, h, system, hold_end: float, window: float = HOLD_WINDOW) -> dict:
    """Quiescent flows of one hold (SI, mean over the last ``window`` before ``hold_end``):
    ``X`` [m] the held position, ``pilot`` q_v,l + q_v,r [m^3/s], ``main`` the main-stage
    leakage at that X, ``total`` their sum. ``h``: SI history arrays (X, qv_l, qv_r)."""
    sel = (t >= hold_end - window - 1e-12) & (t <= hold_end + 1e-12)
    X = float(np.mean(h["X"][sel]))
    pilot = float(np.mean(h["qv_l"][sel] + h["qv_r"][sel]))
    main = float(np.mean(main_stage_leakage(h["X"][sel], system)))
    return {"X": X, "pilot": pilot, "main": main, "total": pilot + main}
