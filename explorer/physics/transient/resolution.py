"""Threshold (dead band) of the position loop: the smallest step of the demand the full model
resolves within a given time, by a short bisection over the step size.

Why a dead band: at null each piezo-valve is held on its seat by the pre-compression
k_rb x0 against the pressure force (eqs 17-18, 34); a small position error drives the
amplifier only K_a K_p e, so the blocking force (eq 23) lifts the valve only once the
integral action has built up the missing force. Small steps therefore wait on the integrator:
the loop resolves them eventually, slowly. The threshold is hence a function of the time
allowed (``within``), here the default hold of the step tests.

Definition: a step s is *resolved* when the spool reaches ``fraction`` (0.5: it has
responded by half the step, the sense of ISO 10770-1's threshold [2], "a change of output")
of s within ``within`` (20 ms, the default hold) of the step, started from the steady null
(the virgin hysteresis state; after motion the remnant force of eq 24 pushes the valves
towards opening, so the virgin threshold is the larger, conservative one). With
``fraction`` = 0.9 (the rise-time criterion of [1]) it is the smallest step whose rise time
is within the hold instead: 230 um against 54 um on the paper's design, whose small steps
are slow rather than ignored.
``threshold_um`` is the smallest resolved step found: bisection in log(s) between ``lo`` and
``hi``, which assumes that a larger step is resolved whenever a smaller one is (the drive
grows with the error). Cost: 2 + ``iterations`` runs of ``within`` each (9 runs of 20 ms, a
few ms each on the paper's design).

References
----------
.. [1] P. Tamburrano et al., Energies 13(9) 2267, 2020. doi:10.3390/en13092267
.. [2] ISO 10770-1:2009, Hydraulic fluid power - Electrically modulated hydraulic control
   valves - Part 1: Test methods for four-port directional flow-control valves, "threshold":
   the smallest change of input that produces a change of output.
"""

from __future__ import annotations

import math

from explorer.core.units import DISPLAY_FACTOR
from explorer.physics.transient.benches import StepTest
from explorer.physics.transient.system import TransientSystem, simulate

__all__ = ["threshold"]

_UM = DISPLAY_FACTOR["um"]


def _resolved(system, step, within, fraction, solver) -> bool:
    test = StepTest(step, hold_time=within, zero_time=1e-4, repeats=1)
    r = simulate(system, test, solver=solver)
    if not r.success:
        return False
    h = r.history()
    t, X = h["t"], h["X"]
    on = t <= within
    return bool((X[on] >= fraction * step).any())


def threshold(
    system: TransientSystem,
    *,
    within: float = 20e-3,
    fraction: float = 0.5,
    lo: float = 1e-6,
    hi: float | None = None,
    iterations: int = 7,
    solver=None,
) -> dict:
    """Threshold of the position loop (see the module docstring): the smallest step [um] the
    full model resolves, by bisection over the step size.

    Parameters
    ----------
    system : the design (:func:`explorer.physics.transient.system_from_study`).
    within : time allowed to resolve a step [s] (20 ms: the default hold of the step tests).
    fraction : the spool must reach this fraction of the step [-] (0.5: it has responded).
    lo, hi : bracket of step sizes [m]; ``hi`` defaults to half the spool stroke.
    iterations : bisections in log(step) after the two end checks (7: the bracket narrows to
        (hi/lo)^(1/128), 5 % for the default 1 um - 0.5 mm).
    solver : overrides ``system.solver``.

    Returns
    -------
    dict: ``threshold_um`` (the smallest step found resolved [um]; ``lo`` if even ``lo`` is
    resolved, NaN if not even ``hi`` is), ``threshold_lower_um`` (the largest step found not
    resolved, 0 if ``lo`` is resolved), ``threshold_runs`` (simulations made).
    """
    if hi is None:
        hi = 0.5 * system.main_stage.max_stroke
    if not (0 < lo < hi) or not (0 < fraction <= 1) or within <= 0:
        raise ValueError("threshold needs 0 < lo < hi, 0 < fraction <= 1 and within > 0")
    runs = 2
    if not _resolved(system, hi, within, fraction, solver):
        return {"threshold_um": math.nan, "threshold_lower_um": hi * _UM, "threshold_runs": 1}
    if _resolved(system, lo, within, fraction, solver):
        return {"threshold_um": lo * _UM, "threshold_lower_um": 0.0, "threshold_runs": runs}
    a, b = lo, hi  # a not resolved, b resolved
    for _ in range(int(iterations)):
        mid = math.sqrt(a * b)
        runs += 1
        if _resolved(system, mid, within, fraction, solver):
            b = mid
        else:
            a = mid
    return {"threshold_um": b * _UM, "threshold_lower_um": a * _UM, "threshold_runs": runs}
