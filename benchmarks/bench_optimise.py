"""Benchmark: one whole Pareto front (200 A_r0 × the six catalog benders, largest stroke margin,
fail-safe x0, paper study) by three methods, all in one process:

1. the optimiser's DPP problem (cvxpy, compiled once, re-solved 1200 times, polished);
2. scipy SLSQP on the same (d, x0) problem from several starts per point;
3. a dense sweep of d (x0 on the fail-safe rule, which is optimal for this objective) refined
   until its worst gap is no larger than the DPP method's.

The reference for the optimality gap is an independent 1-D solution: with x0 on its lower
bound the stroke margin is a concave function of d alone, maximised by bounded Brent search to
1e-15 relative. Gaps are reference minus method, in µm, over the points the reference finds
feasible; "wrong" counts points a method calls feasible when the reference does not, or the
reverse. Run: ``python benchmarks/bench_optimise.py [--points 200] [--starts 5]``.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from explorer.analysis.optimise import _context, _point, inner_problem  # noqa: E402
from explorer.core.units import DISPLAY_FACTOR  # noqa: E402
from explorer.inputs.study import load_study  # noqa: E402
from explorer.optimise_spec import Requirements  # noqa: E402

UM, MM = DISPLAY_FACTOR["um"], DISPLAY_FACTOR["mm"]


def case_data(ctx, A, b):
    """Scalars of one (A_r0, bender) case in scaled units (d mm, x0 µm, N)."""
    _, _, _, h, operating = ctx.stage.ar0_quantities(A)
    h = float(h)
    c = 0.25 * math.pi * ctx.dp / MM**2
    k = b.k_rb / UM
    return dict(
        ok=bool(operating),
        h=h * UM * MM,
        L=b.L_max * UM,
        F=b.F_b_max,
        k=k,
        c=c,
        afs=ctx.stage.fail_safe_factor * c / k,
        dmeter=2 * math.sqrt(h) * MM,
        dmin=ctx.d_lo * MM,
        dmax=ctx.d_hi * MM,
    )


def x0_low(p, d):
    return np.maximum(np.maximum(p["afs"] * d * d, 0.0), (p["c"] * d * d - p["F"]) / p["k"])


def margin(p, d):
    return p["L"] - p["h"] / d - x0_low(p, d)


def reference(p):
    from scipy.optimize import minimize_scalar

    if not p["ok"]:
        return math.nan
    lo, hi = max(p["dmin"], p["dmeter"] * (1 + 1e-9)), p["dmax"]
    if lo > hi:
        return math.nan
    r = minimize_scalar(
        lambda d: -margin(p, d),
        bounds=(lo, hi),
        method="bounded",
        options={"xatol": 1e-15 * hi, "maxiter": 500},
    )
    v = max(-r.fun, margin(p, lo), margin(p, hi))
    return v if v >= 0 else math.nan


def slsqp(p, starts):
    from scipy.optimize import minimize

    if not p["ok"]:
        return math.nan
    lo, hi = max(p["dmin"], p["dmeter"] * (1 + 1e-9)), p["dmax"]
    cons = [
        {"type": "ineq", "fun": lambda z: p["L"] - p["h"] / z[0] - z[1]},
        {"type": "ineq", "fun": lambda z: p["F"] + p["k"] * z[1] - p["c"] * z[0] ** 2},
        {"type": "ineq", "fun": lambda z: z[1] - p["afs"] * z[0] ** 2},
    ]
    best = math.nan
    for d0 in np.linspace(p["dmin"], p["dmax"], starts + 2)[1:-1]:
        z0 = np.array([d0, 0.5 * p["L"]])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            r = minimize(
                lambda z: -(p["L"] - p["h"] / z[0] - z[1]),
                z0,
                method="SLSQP",
                bounds=[(lo, hi), (0.0, None)],
                constraints=cons,
                options={"ftol": 1e-12, "maxiter": 200},
            )
        if not r.success:
            continue
        d, x0 = r.x
        viol = max(
            p["h"] / d + x0 - p["L"],
            p["c"] * d * d - p["F"] - p["k"] * x0,
            p["afs"] * d * d - x0,
            lo - d,
            d - hi,
            -x0,
        )
        if viol <= 1e-9 * p["L"] and not (best >= -r.fun):
            best = -r.fun
    return best


def sweep_d(cases, n):
    """Best stroke margin per case over an n-point d grid (vectorised per case)."""
    out = np.full(len(cases), np.nan)
    for i, p in enumerate(cases):
        if not p["ok"]:
            continue
        d = np.linspace(p["dmin"], p["dmax"], n)
        v = margin(p, d)
        feas = (d > p["dmeter"]) & (v >= 0) & (p["c"] * d * d <= p["F"] + p["k"] * x0_low(p, d))
        if feas.any():
            out[i] = v[feas].max()
    return out


def gaps(ref, got):
    both = np.isfinite(ref) & np.isfinite(got)
    wrong = int((np.isfinite(ref) != np.isfinite(got)).sum())
    g = ref[both] - got[both]
    return (float(g.max()) if g.size else math.nan, float(np.abs(g).mean()) if g.size else math.nan, wrong)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=200)
    ap.add_argument("--starts", type=int, default=5)
    ap.add_argument("--max-n", type=int, default=1_100_000, help="largest d grid of the sweep")
    args = ap.parse_args(argv)
    study = load_study(Path(__file__).resolve().parents[1] / "studies" / "paper.toml")
    ctx = _context(study, "stroke_margin", Requirements(), "CLARABEL", {})
    ds = study.design_space
    A = np.linspace(ds.A_r0.min, ds.A_r0.max, args.points)
    pairs = [(float(a), b) for b in ctx.benders for a in A]
    cases = [case_data(ctx, a, b) for a, b in pairs]

    t = time.perf_counter()
    ref = np.array([reference(p) for p in cases])
    t_ref = time.perf_counter() - t

    inner = inner_problem("stroke_margin")
    _point(ctx, inner, pairs[len(pairs) // 2][0], pairs[len(pairs) // 2][1])  # compile outside the timing
    t = time.perf_counter()
    rows = [_point(ctx, inner, a, b) for a, b in pairs]
    t_dpp = time.perf_counter() - t
    dpp = np.array([r["value"] if r["ok"] else math.nan for r in rows])
    statuses = {}
    for r in rows:
        statuses[r["status"]] = statuses.get(r["status"], 0) + 1

    t = time.perf_counter()
    sl = np.array([slsqp(p, args.starts) for p in cases])
    t_sl = time.perf_counter() - t

    g_dpp = gaps(ref, dpp)
    target = max(g_dpp[0], 1e-9)
    n, reached, t_sw, sw = 1000, False, math.nan, None
    while True:
        t = time.perf_counter()
        sw = sweep_d(cases, n)
        t_sw = time.perf_counter() - t
        reached = gaps(ref, sw)[0] <= target
        if reached or n * 2 > args.max_n:
            break
        n *= 2

    print(
        f"Pareto front: {args.points} A_r0 x {len(ctx.benders)} benders = {len(pairs)} points, "
        f"{int(np.isfinite(ref).sum())} feasible (reference: 1-D bounded Brent, {t_ref:.2f} s)"
    )
    print(f"DPP solver statuses: {statuses}")
    print(f"{'method':<34}{'time s':>9}{'x DPP':>8}{'max gap um':>13}{'mean gap um':>13}{'wrong':>7}")
    for name, tt, g in [
        ("cvxpy DPP (compiled once)", t_dpp, g_dpp),
        (f"scipy SLSQP, {args.starts} starts", t_sl, gaps(ref, sl)),
        (f"dense d sweep, n = {n}", t_sw, gaps(ref, sw)),
    ]:
        print(f"{name:<34}{tt:>9.3f}{tt / t_dpp:>8.2f}{g[0]:>13.3g}{g[1]:>13.3g}{g[2]:>7d}")
    print(
        f"(sweep refined by doubling n from 1000 until its max gap <= the DPP max gap {target:.3g} um: "
        + ("reached)" if reached else f"NOT reached by n = {n}; the time is that of the last grid)")
    )


if __name__ == "__main__":
    main()
