"""The optimiser's sentences: why the optimum is not better (what binds, what one more µm or N
buys), why a front point has no design, and, when nothing meets the requirements, which
requirement or constraint fails and by how much (the elastic problem).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from explorer.analysis.optimise.context import (
    ELASTIC,
    LPM,
    MM,
    MM2,
    SOLVED,
    TIE_TOL,
    UM,
    Ctx,
    argmin_h,
    case_parameters,
    inner_problem,
    options_key,
    x0_bounds,
)
from explorer.analysis.optimise.inner import INNER_CONSTRAINTS, METER_BACKOFF, ElasticProblem
from explorer.analysis.optimise.outer import search
from explorer.inputs.study.optimise import OBJECTIVES

__all__ = ["why_not_better", "diagnose", "infeasible_answer", "fmt", "LABEL", "RELAX_UNIT", "UNIT_TEXT"]


#: human names of the constraints, for the sentences
LABEL = {
    "stroke": "stroke (31)",
    "force": "force (32)",
    "meter": "meter (33)",
    "fail_safe": "fail-safe (34)",
    "seated": "seated at null (k_rb·x0 >= null pressure force + remnant force)",
    "x0_min": "x0 lower bound",
    "x0_max": "x0 upper bound",
    "d_min": "d lower bound",
    "d_max": "d upper bound",
    "qvr_max": "qvr_max requirement",
    "A_r0_min": "A_r0 lower bound of the design space",
    "A_r0_max": "A_r0 upper bound of the design space",
    "operating_point": "operating point (p_r > p_T)",
}

#: unit of each constraint's relaxation, scaled units (display)
RELAX_UNIT = {
    "stroke": "um",
    "force": "N",
    "meter": "mm",
    "fail_safe": "um",
    "seated": "um",
    "x0_min": "um",
    "x0_max": "um",
    "d_min": "mm",
    "d_max": "mm",
}

UNIT_TEXT = {"um": "µm", "N": "N", "mm": "mm", "lpm": "L/min", "": ""}


def diagnose(ctx: Ctx, row: dict, b) -> str:
    """Why an (A_r0, bender) point has no design: no operating point, or the stroke (31) it
    lacks at the best d (a scan of d over the allowed range, x0 at its least allowed value)."""
    if row["status"] == "no_operating_point":
        return "operating_point"
    if np.isfinite(row["d"]):
        return ""
    h = row["h"]
    d_lo = max(ctx.d_lo, 2.0 * math.sqrt(h) * (1.0 + METER_BACKOFF))
    if d_lo > ctx.d_hi:
        return f"meter (33): needs d >= {fmt(2.0 * math.sqrt(h) * MM, 'mm')}, above d_max"
    short = math.inf
    for d in np.linspace(d_lo, ctx.d_hi, 400):
        lo, _ = x0_bounds(ctx, h, b, float(d), row["A_r0"])
        short = min(short, h / d + lo + ctx.reqs.stroke_margin - b.L_max)
    if short > 0:
        return f"stroke (31): short by {fmt(short * UM, 'um')} at the best d"
    return f"not solved ({row['status']})"


def fmt(v, unit="") -> str:
    u = UNIT_TEXT.get(unit, unit)
    if isinstance(v, float) and math.isfinite(v) and abs(v) < 1e-7:
        v = 0.0
    return f"{v:.4g} {u}".strip()


def why_not_better(ctx: Ctx, best: dict, rec: dict, sens: dict) -> str:
    obj = ctx.objective
    name, unit, _ = OBJECTIVES[obj]
    act = [a for a in best["active"].split(";") if a]
    head = (
        f"{best['bender']} at A_r0 = {fmt(rec['A_r0_mm2'], 'mm2')}², d = {fmt(rec['d_mm'], 'mm')}, "
        f"x0 = {fmt(rec['x0_mm'], 'mm')}: stroke margin {fmt(rec['stroke_margin_um'], 'um')}, force margin "
        f"{fmt(rec['force_margin_N'], 'N')}, qvr_max {fmt(rec['qvr_max_lpm'], 'lpm')}."
    ).replace("mm2²", "mm²")
    parts = [head]
    binds = " and ".join(LABEL[a] for a in act) if act else "no constraint"
    parts.append(f"{binds} {'binds' if len(act) <= 1 else 'bind'}")
    if obj == "min_qvr":
        sL, sF = sens.get("per_um_L_max"), sens.get("per_N_F_b_max")
        parts[-1] += (
            f"; qvr_max cannot go lower without breaking them: one more µm of free stroke buys "
            f"{fmt(-sL if sL is not None else math.nan, 'lpm')} less qvr_max, one more N of blocking "
            f"force {fmt(-sF if sF is not None else math.nan, 'lpm')} less"
        )
    else:
        sL, sF = sens.get("per_um_L_max", math.nan), sens.get("per_N_F_b_max", math.nan)
        what = "of d" if obj == "min_d" else f"of {name}"
        parts[-1] += (
            f"; one more µm of free stroke buys {fmt(sL, unit)} {what}, one more N of blocking "
            f"force {fmt(sF, unit)}"
        )
        A_allowed = min(ctx.A_hi, ctx.A_q)
        A_h = argmin_h(ctx, ctx.A_lo, A_allowed)
        if "per_lpm_qvr_max" in sens and A_h >= A_allowed * (1 - 1e-9) and A_allowed < ctx.A_hi:
            sq = sens["per_lpm_qvr_max"]
            parts.append(f"the qvr_max requirement binds: 0.01 L/min more buys {fmt(0.01 * sq, unit)} {what}")
            if sq > 0 and np.isfinite(sL):
                parts[-1] += f", and one more µm of free stroke is worth {fmt(sL / sq, 'lpm')} less qvr_max"
        elif A_h >= ctx.A_hi * (1 - 1e-9) and ctx.h(ctx.A_hi * (1 - 1e-6)) > ctx.h(ctx.A_hi):
            parts.append(
                f"A_r0 is at the design space's upper bound {fmt(ctx.A_hi * MM2)} mm², where x_max·d "
                f"still falls with A_r0: widen it"
            )
        else:
            parts.append(
                "A_r0 sits at the least x_max·d (the flat minimum of x_max over A_r0, to within "
                f"{fmt(TIE_TOL[obj], unit)} of {name}, at the least qvr_max), so more pilot flow "
                "would not help"
            )
    if best["status"] != "optimal":
        parts.append(f"solver status: {best['status']}")
    return "; ".join(parts[1:]).join([parts[0] + " ", "."]) if len(parts) > 1 else parts[0]


def infeasible_answer(ctx: Ctx) -> dict:
    """Name the requirement or constraint that cannot be met and by how much."""
    r = ctx.reqs
    ds = ctx.study.design_space
    if ds.A_r0.max <= ctx.stage.A_r0_min or ctx.A_lo > ctx.A_hi:
        need = ctx.stage.A_r0_min * MM2
        msg = (
            f"no design: p_r <= p_T (no real operating point, eqs 27-29) for every A_r0 of the design space "
            f"(up to {fmt(ds.A_r0.max * MM2)} mm²); A_r0 must exceed {fmt(need)} mm²"
        )
        if not math.isfinite(need) or need < ds.A_r0.max * MM2 and ctx.A_lo > ctx.A_hi:
            msg = (
                "no design: no A_r0 gives a real operating point (p_r <= p_T, eqs 27-29): the main stage "
                "(velocity, damping, flow force, spool end area) needs more pressure than p_S - p_T "
                "gives, whatever the fixed orifice"
            )
        return {
            "feasible": False,
            "status": "infeasible",
            "message": msg,
            "violations": [
                {"constraint": "operating_point", "short_by": need - ds.A_r0.max * MM2, "unit": "mm²"}
            ],
        }
    if r.qvr_max is not None and ctx.A_q < ctx.A_lo:
        q0 = ctx.qvr(ctx.A_lo) * LPM
        msg = (
            f"qvr_max <= {fmt(r.qvr_max * LPM, 'lpm')} cannot be met: the least qvr_max with a real operating "
            f"point in the design space is {fmt(q0, 'lpm')} (A_r0 = {fmt(ctx.A_lo * MM2)} mm²), "
            f"short by {fmt(q0 - r.qvr_max * LPM, 'lpm')}"
        )
        return {
            "feasible": False,
            "status": "infeasible",
            "message": msg,
            "violations": [{"constraint": "qvr_max", "short_by": q0 - r.qvr_max * LPM, "unit": "L/min"}],
        }
    # elastic problem at the least-h A_r0 of the allowed interval: its least total slack is
    # non-decreasing in h, so this is the closest any A_r0 gets
    key = options_key(ctx.options)
    if key not in ELASTIC:
        ELASTIC[key] = ElasticProblem()
    el = ELASTIC[key]
    A_hi = min(ctx.A_hi, ctx.A_q)
    A = argmin_h(ctx, ctx.A_lo, A_hi)
    h = ctx.h(A)
    closest = None
    for b in ctx.benders:
        p = case_parameters(ctx, h, b)
        el.set(p)
        status, d, x0, s = el.solve(ctx.solver, ctx.options)
        if status not in SOLVED:
            ctx.warnings.append(f"elastic problem for {b.name}: solver status {status}")
            continue
        total = float(el.problem.value)
        if closest is None or total < closest[0]:
            closest = (total, b, d, x0, s, p)
    if closest is None:
        return {
            "feasible": False,
            "status": "solver_failed",
            "message": "no design found and the diagnosis failed: " + "; ".join(ctx.warnings),
            "violations": [],
        }
    total, b, d, x0, s, p = closest
    viol = []
    for c in INNER_CONSTRAINTS:
        scale = {"um": p["L"], "N": p["F"], "mm": p["dmeter"]}[RELAX_UNIT[c]]
        if s[c] > 1e-6 * scale:
            what = LABEL[c]
            if c == "stroke" and r.stroke_margin:
                what = f"stroke_margin >= {fmt(r.stroke_margin * UM, 'um')} (31)"
            if c == "force" and r.force_margin:
                what = f"force_margin >= {fmt(r.force_margin, 'N')} (32)"
            viol.append(
                {"constraint": c, "requirement": what, "short_by": s[c], "unit": UNIT_TEXT[RELAX_UNIT[c]]}
            )
    misses = ", ".join(
        f"{v['requirement']} by {fmt(v['short_by'], RELAX_UNIT[v['constraint']])}" for v in viol
    )
    where = f"{b.name} at A_r0 = {fmt(A * MM2)} mm² (least x_max·d allowed), d = {fmt(d)} mm, x0 = {fmt(x0 / 1e3)} mm"
    msg = f"no design meets the requirements; the closest is {where}, which misses {misses or 'nothing measurable'}"
    if r.qvr_max is not None and ctx.A_q < ctx.A_hi:
        c2 = replace(ctx, reqs=replace(r, qvr_max=None), objective="min_qvr", A_q=ctx.A_hi)
        best, _ = search(c2, inner_problem("min_qvr", ctx.options))
        if best is not None:
            msg += (
                f"; without the qvr_max requirement the others are met from qvr_max = "
                f"{fmt(best['qvr_max'] * LPM, 'lpm')} ({best['bender']})"
            )
    return {
        "feasible": False,
        "status": "infeasible",
        "message": msg,
        "violations": viol,
        "closest": {"bender": b.name, "A_r0_mm2": A * MM2, "d_mm": d, "x0_mm": x0 / 1e3},
    }
