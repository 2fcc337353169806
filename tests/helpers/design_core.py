"""The samples of a yield through the design core, one sample at a time: an independent check
of the compiled yield kernel (explorer.analysis.robust.tolerances.yield_arrays)."""

from __future__ import annotations

import dataclasses

from explorer.physics.constraints import evaluate_arrays


def design_core_samples(stage, benders, A, d, b, x0, s, q_max=None, fail_safe_factor=1.0):
    """Each sample of ``s`` (``draw_samples``) of the design (A, d, benders[b], x0) through
    :func:`explorer.physics.constraints.evaluate_arrays`, one stage per sample (its q_null solves
    the floating valve's force balance by bisection; the kernel uses a closed form).

    Returns ``(ok, stroke_margin, force_margin)``, one entry per sample; ``ok``: every constraint
    holds, the valve stays shut with no voltage (k_rb x0 >= fail_safe_factor F_flow0) and, with
    ``q_max``, the null leakage is at most q_max."""
    sm, fm, ok = [], [], []
    bb = benders[b]
    for j in range(s.n):
        oil = dataclasses.replace(
            stage.oil, discharge_coefficient=stage.oil.discharge_coefficient * s.Cd_mul[j]
        )
        opp = dataclasses.replace(
            stage.operating_point, supply_pressure=stage.operating_point.supply_pressure + s.pP_add[j]
        )
        stj = dataclasses.replace(stage, oil=oil, operating_point=opp)
        K = bb.k_rb * s.bender_mul[2, b, j]
        xs = max(x0 + s.x0_add[j], 0.0)
        e = evaluate_arrays(
            stj,
            A * s.A_mul[j],
            d + s.d_add[j],
            bb.L_max * s.bender_mul[0, b, j],
            bb.F_b_max * s.bender_mul[1, b, j],
            K,
            xs,
            fail_safe=False,
        )
        sm.append(float(e["stroke_margin"]))
        fm.append(float(e["force_margin"]))
        ok.append(
            bool(e["feasible"])
            and K * xs >= fail_safe_factor * float(e["F_flow0"])
            and (q_max is None or float(e["q_null"]) <= q_max * (1 + 1e-9))
        )
    return ok, sm, fm
