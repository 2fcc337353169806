"""The context of one optimise() call (bounds, benders, requirements), the compiled inner
problems (one per objective and solver options) and the closed-form helpers along A_r0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from explorer.analysis.optimise.inner import InnerProblem, scaled_parameters
from explorer.core.errors import CatalogError
from explorer.core.units import DISPLAY_FACTOR
from explorer.inputs.study.optimise import SEATED_AT_NULL_DEFAULT, Requirements
from explorer.physics import simplified as sm

__all__ = [
    "Ctx",
    "make_context",
    "inner_problem",
    "case_parameters",
    "x0_bounds",
    "x0_seated",
    "bisect_qvr",
    "argmin_h",
    "SOLVED",
    "TIE_TOL",
    "ACTIVE_TOL",
    "BISECT_RTOL",
    "MAX_ULP_STEPS",
    "MAX_BISECT",
    "first_operating",
]

F = DISPLAY_FACTOR

MM, UM, MM2, LPM = F["mm"], F["um"], F["mm2"], F["lpm"]

#: two objective values closer than this are a tie (display units of the objective); it is far
#: above the polished solution's noise (the value is recomputed in closed form from d)
TIE_TOL = {
    "stroke_margin": 1e-6,
    "force_margin": 1e-6,
    "min_normalised_margin": 1e-9,
    "min_d": 1e-9,
    "min_qvr": 1e-9,
}

#: a slack this small (relative to the constraint's scale) counts as an active constraint
ACTIVE_TOL = 1e-6

#: relative bisection width along A_r0
BISECT_RTOL = 1e-11

#: bounds of the searches along A_r0 (each ends with an answer when its bound is hit): ulp steps
#: off a closed-form bound (it is exact to a few ulps), and halvings of a bisection (a double
#: has 52 bits of mantissa and 11 of exponent, so 1100 halvings reach any width)
MAX_ULP_STEPS = 64
MAX_BISECT = 1100

SOLVED = ("optimal", "optimal_inaccurate")


def options_key(options) -> tuple:
    return tuple(sorted((str(k), repr(v)) for k, v in (options or {}).items()))


def inner_problem(objective: str = "stroke_margin", solver_options: dict | None = None) -> InnerProblem:
    """The compiled DPP problem of ``objective`` (cached: built once per process).

    One instance per set of solver options: cvxpy keeps the solver object between solves
    (warm start) and with it the options of the last call, so options must not leak from one
    optimise() call into the next.
    """
    key = ("stroke_margin" if objective == "min_qvr" else objective, options_key(solver_options))
    if key not in INNER:
        INNER[key] = InnerProblem(key[0])
    return INNER[key]


INNER: dict = {}

ELASTIC: dict = {}


@dataclass
class Ctx:
    study: object
    stage: object
    objective: str
    reqs: Requirements
    benders: list
    fail_safe: bool
    d_lo: float
    d_hi: float
    x0_lo: float
    x0_hi: float
    A_lo: float
    A_hi: float  # design-space upper bound
    A_q: float  # upper bound from the qvr_max requirement (= A_hi without one)
    solver: str
    options: dict
    warnings: list = field(default_factory=list)
    seated: bool = False  # seated at null after motion ([optimise.requirements] seated_at_null)

    @property
    def dp(self) -> float:
        op = self.stage.operating_point
        return op.supply_pressure - op.tank_pressure

    def h(self, A):
        return float(self.stage.ar0_quantities(A)[3])

    def qvr(self, A):
        return float(self.stage.ar0_quantities(A)[2])


def make_context(study, objective, reqs, solver, options) -> Ctx:
    stage = study.stage()
    ds = study.design_space
    if reqs.benders is not None:
        unknown = [n for n in reqs.benders if n not in study.catalog.names]
        if unknown:
            raise CatalogError(
                f"unknown bender {unknown[0]!r} in [optimise.requirements].benders; known: "
                f"{', '.join(study.catalog.names)}"
            )
        benders = [study.catalog[n] for n in reqs.benders]
    else:
        benders = list(study.benders)
    # one x0 rule for the sweep and the optimiser: x0 is free between its lower bound (eq (34)'s
    # fail-safe value when the fail-safe constraint is on, else (32)) and the stroke limit, as on
    # the sweep's free x0 axis (x0 = "free"); with x0 = "fail-safe" the sweep sets x0 to eq (34)'s
    # value whatever [constraints] fail_safe says, so that value bounds x0 here too
    rule_fs = ds.x0_rule == "fail-safe"
    fail_safe = (study.fail_safe or rule_fs) if reqs.fail_safe is None else reqs.fail_safe
    d_lo = max(ds.d.min, reqs.d_min if reqs.d_min is not None else 0.0)
    d_hi = min(ds.d.max, reqs.d_max if reqs.d_max is not None else math.inf)
    if isinstance(ds.x0, str):
        x0_lo, x0_hi = 0.0, math.inf
    else:
        x0_lo, x0_hi = max(0.0, ds.x0.min), ds.x0.max
    A_hi = ds.A_r0.max
    A_lo = first_operating(stage, max(ds.A_r0.min, stage.A_r0_min * (1.0 + 1e-12)), A_hi)
    ctx = Ctx(
        study,
        stage,
        objective,
        reqs,
        benders,
        fail_safe,
        d_lo,
        d_hi,
        x0_lo,
        x0_hi,
        A_lo,
        A_hi,
        A_hi,
        solver,
        dict(options or {}),
        seated=SEATED_AT_NULL_DEFAULT if reqs.seated_at_null is None else bool(reqs.seated_at_null),
    )
    if reqs.qvr_max is not None and A_lo <= A_hi:
        q = reqs.qvr_max
        if ctx.qvr(A_hi) > q:
            ctx.A_q = bisect_qvr(ctx, q, A_lo, A_hi) if ctx.qvr(A_lo) <= q else -math.inf
    return ctx


def first_operating(stage, lo: float, hi: float) -> float:
    """Least A_r0 >= ``lo`` with a real operating point (eqs 27-29), or +inf if none up to ``hi``.

    ``lo`` is the closed-form bound A_r0_min, exact up to rounding: a few ulps above it the
    operating point exists. The search is bounded (it used to step ulp by ulp for ever when no
    A_r0 operates, e.g. with an extreme damping or velocity): :data:`MAX_ULP_STEPS` ulps, then a
    bisection of at most :data:`MAX_BISECT` halvings on [lo, hi] of the operating flag.
    """

    def operates(A: float) -> bool:
        return bool(stage.ar0_quantities(A)[4])

    if not math.isfinite(lo) or not math.isfinite(hi):
        return math.inf
    A = lo
    for _ in range(MAX_ULP_STEPS):
        if A > hi:
            return math.inf
        if operates(A):
            return A
        A = float(np.nextafter(A, math.inf))
    if not operates(hi):
        return math.inf  # no operating point anywhere in the design space
    a, z = A, hi  # not operates(a), operates(z)
    for _ in range(MAX_BISECT):
        m = 0.5 * (a + z)
        if not a < m < z:
            break
        a, z = (a, m) if operates(m) else (m, z)
    return z


def bisect_qvr(ctx: Ctx, q: float, lo: float, hi: float) -> float:
    """Largest A_r0 in [lo, hi] with qvr_max(A_r0) <= q (qvr_max increasing in A_r0)."""
    a, info = brentq(
        lambda A: ctx.qvr(A) - q,
        lo,
        hi,
        xtol=1e-24,
        rtol=4 * np.finfo(float).eps,
        maxiter=MAX_BISECT,
        full_output=True,
        disp=False,
    )
    if not info.converged or not math.isfinite(a):
        return lo  # qvr(lo) <= q is the caller's precondition
    for _ in range(MAX_ULP_STEPS):  # brentq's root is within a few ulps of the bound
        if ctx.qvr(a) <= q:
            return a
        a = float(np.nextafter(a, -math.inf))
    return lo


def argmin_h(ctx: Ctx, lo: float, hi: float) -> float:
    """A_r0 of least h = x_max·d in [lo, hi] (h is unimodal in A_r0)."""
    if hi <= lo:
        return lo
    r = minimize_scalar(ctx.h, bounds=(lo, hi), method="bounded", options={"xatol": 1e-10 * hi})
    cands = [lo, hi, float(r.x)]
    return min(cands, key=ctx.h)


def case_parameters(ctx: Ctx, h: float, b) -> dict:
    r = ctx.reqs
    return scaled_parameters(
        h=h,
        L_max=b.L_max,
        F_b_max=b.F_b_max,
        k_rb=b.k_rb,
        dp=ctx.dp,
        fail_safe=ctx.fail_safe,
        factor=ctx.stage.fail_safe_factor,
        s_req=r.stroke_margin,
        f_req=r.force_margin,
        d_lo=ctx.d_lo,
        d_hi=ctx.d_hi,
        x0_lo=ctx.x0_lo,
        x0_hi=ctx.x0_hi,
        seated=ctx.seated,
        F_remnant=float(ctx.stage.F_remnant(b.F_b_max)),
    )


def x0_seated(ctx: Ctx, b, d: float, A: float | None = None) -> float:
    """Least x0 [m] that keeps the valve seated at null after motion: k_rb·x0 = (p_null − p_T)·π d²/4
    + K_dv·|n|, with p_null the seated null pressure of eqs (11), (14), (16) (the design core's
    :func:`explorer.physics.simplified.null_float_eq11_14_18` at x = 0, same valve area); ``A`` None:
    the conservative p_null = p_P of the inner problem."""
    st = ctx.stage
    An = 0.25 * math.pi * d * d
    ratio = 1.0
    if A is not None:
        Av = float(sm.valve_area_eq15_16(0.0, d, st.roughness, st.bore_exponent))
        ratio = A * A / (A * A + Av * Av)
    return (ctx.dp * ratio * An + float(st.F_remnant(b.F_b_max))) / b.k_rb


def x0_bounds(ctx: Ctx, h: float, b, d: float, A: float | None = None):
    """The interval of feasible x0 [m] at this d (may be empty), with small safe back-offs so that
    the design core's strict tests pass in floating point. ``A``: the A_r0 of the case, for the
    exact seated-at-null bound (None: the conservative one, p_null = p_P)."""
    r = ctx.reqs
    lo = ctx.x0_lo
    if ctx.seated:
        lo = max(lo, x0_seated(ctx, b, d, A) * (1.0 + 1e-12))
    if ctx.fail_safe:
        # 1e-12 relative: survives a round trip through the display units (mm) in the tables
        lo = max(lo, float(ctx.stage.x0_failsafe(d, b.k_rb)) * (1.0 + 1e-12))
    need = float(ctx.stage.F_flow0(d)) + r.force_margin - b.F_b_max
    if need > 0:
        lo = max(lo, need / b.k_rb * (1.0 + 1e-12))
    hi = min(ctx.x0_hi, (b.L_max - r.stroke_margin - h / d) - 1e-12 * b.L_max)
    return lo, hi


def snap(v, bounds, scale):
    for bnd in bounds:
        if abs(v - bnd) <= 1e-7 * scale:
            return bnd
    return v
