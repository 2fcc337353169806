"""The exact outer search: one (A_r0, bender) case solved and polished onto its constraints, the
best A_r0 of each bender by bisection on the monotone feasibility along A_r0, and the front grid.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from explorer.analysis.optimise.context import (
    ACTIVE_TOL,
    BISECT_RTOL,
    LPM,
    MAX_BISECT,
    MM,
    SOLVED,
    TIE_TOL,
    UM,
    Ctx,
    argmin_h,
    case_parameters,
    snap,
    x0_bounds,
    x0_seated,
)
from explorer.analysis.optimise.inner import METER_BACKOFF, InnerProblem

__all__ = ["solve_point", "best_for_bender", "best_listed", "best_listed_d", "search", "front_rows"]


def solve_point(ctx: Ctx, inner: InnerProblem, A: float, b) -> dict:
    """Solve and polish one (A_r0, bender) case; a row of SI values, status and duals."""
    _, _, qvr, h, operating = ctx.stage.ar0_quantities(A)
    qvr, h = float(qvr), float(h)
    row = {
        "bender": b.name,
        "A_r0": A,
        "qvr_max": qvr,
        "h": h,
        "d": math.nan,
        "x0": math.nan,
        "status": "",
        "duals": {},
        "ok": False,
        "active": "",
    }
    if not bool(operating):
        row["status"] = "no_operating_point"
        return row
    values = case_parameters(ctx, h, b)
    inner.set(values)
    status, d_mm, x0_um, duals = inner.solve(ctx.solver, ctx.options)
    row["status"], row["duals"] = status, duals
    if status not in SOLVED:
        return row
    d_lo = max(ctx.d_lo, 2.0 * math.sqrt(h) * (1.0 + METER_BACKOFF))
    d = min(max(d_mm / MM, d_lo), ctx.d_hi)
    d = snap(d, (d_lo, ctx.d_hi), d)
    listed = ctx.study.design_space.d.explicit
    if listed is not None:  # the bores one can drill: the best of the list, exactly
        pick = best_listed_d(ctx, h, b, [float(v) for v in listed if d_lo <= v <= ctx.d_hi], A)
        if pick is None:
            row["status"] = "infeasible"
            return row
        d, x0_um = pick[0], pick[1] * UM  # (the duals and sensitivities stay the continuous problem's)
    lo, hi = x0_bounds(ctx, h, b, d, A)
    if lo > hi:
        row["status"] = status + "; polish_failed"
        return row
    obj = ctx.objective
    if obj in ("stroke_margin", "min_qvr", "min_d"):
        x0 = lo
    elif obj == "force_margin":
        x0 = hi
    else:
        x0 = snap(min(max(x0_um / UM, lo), hi), (lo, hi), b.L_max)
    row.update(d=d, x0=x0, ok=True)
    row["active"] = ";".join(_active(ctx, h, b, d, x0, d_lo, A))
    row["value"] = _value(obj, ctx, h, b, d, x0)
    row.update(_sensitivities(ctx, values, duals, d * MM, x0 * UM, A))
    return row


def best_listed_d(ctx: Ctx, h: float, b, values, A: float | None = None) -> tuple[float, float] | None:
    """(d, x0) [m] of the best listed nozzle bore for one (A_r0, bender) case, or None: for a fixed
    d the objective is monotone in x0 (stroke margin falls, force margin rises with it), so the
    best x0 is a bound of :func:`explorer.analysis.optimise.context.x0_bounds`, or for the normalised
    margin the crossing of the stroke and force margins clipped to them; ties to the smaller d."""
    obj = ctx.objective
    best = None
    for d in sorted(values):
        lo, hi = x0_bounds(ctx, h, b, d, A)
        if lo > hi:
            continue
        if obj in ("stroke_margin", "min_qvr", "min_d"):
            x0 = lo
        elif obj == "force_margin":
            x0 = hi
        else:  # min(sm/L, fm/F): equal where (L - h/d - x0)/L = (F + k x0 - F0)/F
            F0 = float(ctx.stage.F_flow0(d))
            cross = ((b.L_max - h / d) / b.L_max - (b.F_b_max - F0) / b.F_b_max) / (
                1.0 / b.L_max + b.k_rb / b.F_b_max
            )
            x0 = min(max(cross, lo), hi)
        score = _score(obj, _value(obj, ctx, h, b, d, x0))
        if best is None or score > best[0] + TIE_TOL[obj]:
            best = (score, d, x0)
    return None if best is None else (best[1], best[2])


def _active(ctx: Ctx, h, b, d, x0, d_meter, A=None) -> list[str]:
    r = ctx.reqs
    F0 = float(ctx.stage.F_flow0(d))
    out = []
    if b.L_max - r.stroke_margin - h / d - x0 <= ACTIVE_TOL * b.L_max:
        out.append("stroke")
    if b.F_b_max - r.force_margin + b.k_rb * x0 - F0 <= ACTIVE_TOL * b.F_b_max:
        out.append("force")
    if d - d_meter <= ACTIVE_TOL * d and d_meter >= ctx.d_lo:
        out.append("meter")
    seated = ctx.seated and x0 - x0_seated(ctx, b, d, A) <= ACTIVE_TOL * b.L_max
    if ctx.fail_safe and x0 - float(ctx.stage.x0_failsafe(d, b.k_rb)) <= ACTIVE_TOL * b.L_max:
        out.append("fail_safe")
    if seated:
        out.append("seated")
    if (
        "fail_safe" not in out
        and not seated
        and x0 - ctx.x0_lo <= ACTIVE_TOL * b.L_max
        and "force" not in out
    ):
        out.append("x0_min")
    if x0 >= ctx.x0_hi - ACTIVE_TOL * b.L_max:
        out.append("x0_max")
    if d - ctx.d_lo <= ACTIVE_TOL * d and "meter" not in out:
        out.append("d_min")
    if ctx.d_hi - d <= ACTIVE_TOL * d:
        out.append("d_max")
    return out


def _value(obj, ctx, h, b, d, x0) -> float:
    """The objective in its display unit, in closed form from the polished design."""
    F0 = float(ctx.stage.F_flow0(d))
    sm = b.L_max - h / d - x0
    fm = b.F_b_max + b.k_rb * x0 - F0
    if obj in ("stroke_margin", "min_qvr"):
        return sm * UM
    if obj == "force_margin":
        return fm
    if obj == "min_normalised_margin":
        return min(sm / b.L_max, fm / b.F_b_max, 1.0 - 4.0 * h / (d * d))
    return d * MM


def _score(obj, value) -> float:
    """Larger is better."""
    return -value if obj == "min_d" else value


def _sensitivities(ctx: Ctx, p: dict, duals: dict, d: float, x0: float, A: float) -> dict:
    """Rates of the objective (display unit) per µm of L_max, per N of F_b,max and per L/min of
    qvr_max (moving A_r0), from the dual values by the envelope theorem (scaled units)."""
    obj = ctx.objective
    lam = {k: (v if np.isfinite(v) else 0.0) for k, v in duals.items()}
    g = lambda k: lam.get(k, 0.0)  # noqa: E731
    hs, L, Fb, k, c = p["h"], p["L"], p["F"], p["k"], p["c"]
    if obj in ("stroke_margin", "min_qvr"):
        dL, dF, dh = 1.0 + g("stroke"), g("force"), -1.0 / d
    elif obj == "force_margin":
        dL, dF, dh = g("stroke"), 1.0 + g("force"), 0.0
    elif obj == "min_normalised_margin":
        dL = g("stroke") + g("norm_stroke") * (hs / d + x0) / L**2
        dF = g("force") + g("norm_force") * (c * d * d - k * x0) / Fb**2
        dh = -g("norm_stroke") / (L * d) - g("norm_meter") * 4.0 * (MM / UM) / (d * d)
    else:  # min_d: the objective is -d [mm]
        dL, dF, dh = g("stroke"), g("force"), 0.0
    dh += -g("stroke") / d - g("meter") * p["dmeter"] / (2.0 * hs)
    dF -= g("seated") * p["bst"] / Fb  # the remnant force K_dv·|n| grows with F_b,max
    if obj == "min_d":
        dL, dF, dh = -dL, -dF, -dh  # report d/d(.) of d itself (negative = d shrinks)
    # dh/dA and dqvr/dA from the closed forms, central difference (smooth functions)
    eps = 1e-6 * A
    _, _, q2, h2, _ = ctx.stage.ar0_quantities(np.array([A - eps, A + eps]))
    dh_dA = (h2[1] - h2[0]) / (2 * eps) * UM * MM
    dq_dA = (q2[1] - q2[0]) / (2 * eps) * LPM
    return {"sens_L_max": dL, "sens_F_b_max": dF, "sens_qvr_max": dh * dh_dA / dq_dA}


def _meets(ctx: Ctx, row: dict) -> bool:
    return bool(row.get("ok"))


def best_for_bender(ctx: Ctx, inner: InnerProblem, b, A_hi: float) -> dict | None:
    """The exact optimum of one bender over A_r0 in [ctx.A_lo, A_hi], or None if infeasible."""
    lo = ctx.A_lo
    if A_hi < lo:
        return None
    listed = ctx.study.design_space.A_r0.explicit
    if listed is not None:  # the orifices one can buy: the best of the list, exactly
        return best_listed(ctx, inner, b, [float(a) for a in listed if lo <= a <= A_hi])
    A_h = argmin_h(ctx, lo, A_hi)
    best = solve_point(ctx, inner, A_h, b)
    if not _meets(ctx, best):
        return None
    obj = ctx.objective
    if obj == "min_qvr":
        ok = lambda r: _meets(ctx, r)  # noqa: E731
    else:
        target = _score(obj, best["value"]) - TIE_TOL[obj]
        ok = lambda r: _meets(ctx, r) and _score(obj, r["value"]) >= target  # noqa: E731
    first = solve_point(ctx, inner, lo, b)
    if ok(first):
        return first
    a, z = lo, A_h  # ok(z), not ok(a); ok is monotone on [lo, A_h]
    for _ in range(MAX_BISECT):  # bounded: ends at the width or when m is a or z
        if not z - a > BISECT_RTOL * z:
            break
        m = 0.5 * (a + z)
        if not a < m < z:
            break
        r = solve_point(ctx, inner, m, b)
        if ok(r):
            z, best = m, r
        else:
            a = m
    return best


def best_listed(ctx: Ctx, inner: InnerProblem, b, values) -> dict | None:
    """The best of the listed A_r0 ``values`` for one bender, each solved exactly (enumeration:
    a list of A_r0 in the design space is the sizes one can buy), or None if none is feasible;
    ties (within TIE_TOL) go to the least qvr_max."""
    rows = [r for r in (solve_point(ctx, inner, a, b) for a in values) if _meets(ctx, r)]
    if not rows:
        return None
    obj = ctx.objective
    if obj == "min_qvr":
        return min(rows, key=lambda r: (r["qvr_max"], -_score(obj, r["value"])))
    top = max(_score(obj, r["value"]) for r in rows)
    return min([r for r in rows if _score(obj, r["value"]) >= top - TIE_TOL[obj]], key=lambda r: r["qvr_max"])


def search(ctx: Ctx, inner: InnerProblem, A_hi: float | None = None):
    """(best row, per-bender rows) over the catalog selection."""
    A_hi = min(ctx.A_hi, ctx.A_q) if A_hi is None else A_hi
    rows = [best_for_bender(ctx, inner, b, A_hi) for b in ctx.benders]
    cands = [r for r in rows if r is not None]
    if not cands:
        return None, rows
    obj = ctx.objective
    if obj == "min_qvr":
        best = min(cands, key=lambda r: (r["qvr_max"], -r["value"]))
    else:
        top = max(_score(obj, r["value"]) for r in cands)
        tied = [r for r in cands if _score(obj, r["value"]) >= top - TIE_TOL[obj]]
        best = min(tied, key=lambda r: r["qvr_max"])
    return best, rows


def front_rows(ctx: Ctx, inner: InnerProblem, points: int) -> list[dict]:
    ds = ctx.study.design_space
    rng = replace(ds.A_r0, n=points, explicit=None) if ds.A_r0.explicit is None else ds.A_r0
    A = (
        rng.values()
        if rng.explicit is not None
        else (
            np.geomspace(rng.min, rng.max, points)
            if rng.scale == "log"
            else np.linspace(rng.min, rng.max, points)
        )
    )
    return [solve_point(ctx, inner, float(a), b) for b in ctx.benders for a in A]
