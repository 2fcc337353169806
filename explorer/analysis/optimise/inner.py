"""The inner convex problem of the optimiser: (d, x0) for one A_r0 and one bender, as a
parametrised (DPP) cvxpy problem compiled once and re-solved.

With h = x_max·d fixed by A_r0 (eqs 27–30), every constraint is convex in (d, x0) for d > 0:

==============  =====================================================  =========
name            constraint (scaled units: d [mm], x0 [µm], forces [N])  eq
==============  =====================================================  =========
``stroke``      h·inv_pos(d) + x0 <= L_max − s_req                     (31)
``force``       c·d² <= F_b,max − f_req + k_rb·x0,  c = π/4·(p_P − p_T) (32)
``meter``       d >= 2·√h·(1 + 1e-9)   (x_max < d/4, strict)            (33)
``fail_safe``   x0 >= a·d²,  a = 1.2·c/k_rb (0 when eq 34 is off)       (34)
``seated``      x0 >= (c·d² + F_rem)/k_rb  (0 when seated_at_null is off)  (11, 14, 16, 18, 23)
``x0_min``      x0 >= x0_lo   (0, or the x0 range's minimum)
``x0_max``      x0 <= x0_hi   (the x0 range's maximum)
``d_min``       d >= d_lo     (design space and requirement)
``d_max``       d <= d_hi
==============  =====================================================  =========

``seated``: shut at null after motion, k_rb·x0 >= (p_null − p_T)·π d²/4 + K_dv·|n| (the
closure member does not float off its seat, :func:`explorer.physics.simplified.null_float_eq11_14_18`).
Linear in x0; the exact p_null − p_T = (p_P − p_T)·A_r0²/(A_r0² + A_l,v²), A_l,v = π d r, makes
the right side c·d²/(1 + (π r d/A_r0)²), convex in d only for (π r d/A_r0)² < 1/3 (d below
about 18 mm at A_r0 = 0.1 mm², r = 1 µm: everywhere in practice) and a ratio that DCP does not
accept, so not DPP. The constraint here bounds it conservatively with p_null <= p_P (the same
form as eq 34 plus a constant, DPP, and independent of A_r0, which keeps the outer search's
monotonicity in h); it is stricter than the exact one by c·d²·(π r d/A_r0)² / k_rb, 5e-4 of
the pressure force (0.016 µm of x0) at the paper study's seated optimum (CMBR08, d = 0.81 mm). The polish
(:func:`explorer.analysis.optimise.context.x0_bounds`) then puts x0 on the exact bound.

Every coefficient is a ``cvxpy.Parameter``: the problem is built and canonicalised once per
objective, and ``Problem.is_dpp()`` holds, so a re-solve only refills the cone program's data.
Scaled units are the display units (mm, µm, N), which keeps the cone data near 1 and makes
the dual values read directly as "objective unit per µm (or N, or mm) of relaxation".
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from explorer.core.units import DISPLAY_FACTOR

__all__ = [
    "InnerProblem",
    "ElasticProblem",
    "scaled_parameters",
    "INNER_CONSTRAINTS",
    "NORM_CONSTRAINTS",
    "METER_BACKOFF",
]

MM, UM = DISPLAY_FACTOR["mm"], DISPLAY_FACTOR["um"]

#: constraints of every inner problem, in report order
INNER_CONSTRAINTS = ("stroke", "force", "meter", "fail_safe", "seated", "x0_min", "x0_max", "d_min", "d_max")
#: epigraph constraints of the min_normalised_margin objective (t <= each normalised margin)
NORM_CONSTRAINTS = ("norm_stroke", "norm_force", "norm_meter")

#: relative back-off of (33): the design core requires x_max < d/4 strictly
METER_BACKOFF = 1e-9
#: weight of the rule and bound slacks against the stroke and force slacks in the elastic problem
HARD_WEIGHT = 1e3

_NONNEG = (
    "h",
    "k",
    "c",
    "afs",
    "ast",
    "bst",
    "dmeter",
    "dmin",
    "dmax",
    "x0lo",
    "x0hi",
    "L",
    "F",
    "hL",
    "invL",
    "kF",
    "cF",
    "h4",
    "wL",
    "wF",
    "wd",
)
_SIGNED = ("Lms", "Fmf")


def scaled_parameters(
    *,
    h,
    L_max,
    F_b_max,
    k_rb,
    dp,
    fail_safe,
    factor,
    s_req,
    f_req,
    d_lo,
    d_hi,
    x0_lo,
    x0_hi,
    seated=False,
    F_remnant=0.0,
) -> dict:
    """Parameter values (scaled units) of one case, from SI inputs.

    Parameters
    ----------
    h : x_max·d of the A_r0 [m^2]
    L_max, F_b_max, k_rb : bender free stroke [m], blocking force [N], stiffness [N/m]
    dp : p_P − p_T [Pa]
    fail_safe : bool, whether eq (34) is a constraint; factor : its 1.2 [-]
    s_req, f_req : required stroke [m] and force [N] margins
    d_lo, d_hi : bounds on d [m]; x0_lo, x0_hi : bounds on x0 [m] (x0_hi may be inf)
    seated : bool, whether the seated-at-null constraint applies; F_remnant : K_dv·|n| [N]
    """
    hs = h * UM * MM  # [µm·mm]
    L = L_max * UM  # [µm]
    k = k_rb / UM  # [N/µm]
    c = 0.25 * math.pi * dp / MM**2  # [N/mm²]
    dmeter = 2.0 * math.sqrt(h) * MM * (1.0 + METER_BACKOFF)
    return {
        "h": hs,
        "L": L,
        "F": F_b_max,
        "k": k,
        "c": c,
        "afs": factor * c / k if fail_safe else 0.0,
        "ast": c / k if seated else 0.0,
        "bst": F_remnant / k if seated else 0.0,
        "Lms": L - s_req * UM,
        "Fmf": F_b_max - f_req,
        "dmeter": dmeter,
        "dmin": d_lo * MM,
        "dmax": d_hi * MM,
        "x0lo": x0_lo * UM,
        "x0hi": min(x0_hi * UM, 1e7),
        "hL": hs / L,
        "invL": 1.0 / L,
        "kF": k / F_b_max,
        "cF": c / F_b_max,
        "h4": 4.0 * h * MM**2,
        "wL": 1.0 / L,
        "wF": 1.0 / F_b_max,
        "wd": 1.0 / max(dmeter, d_lo * MM, 1e-12),
    }


class _Base:
    def __init__(self):
        import cvxpy as cp  # deferred: cvxpy takes about 1 s to import; only the optimiser needs it

        self.cp = cp
        self.p = {n: cp.Parameter(nonneg=True, name=n, value=1.0) for n in _NONNEG}
        self.p.update({n: cp.Parameter(name=n, value=1.0) for n in _SIGNED})
        self.d = cp.Variable(name="d_mm")
        self.x0 = cp.Variable(name="x0_um")

    def set(self, values: dict) -> None:
        for name, v in values.items():
            self.p[name].value = float(v)

    def is_dpp(self) -> bool:
        return self.problem.is_dpp()

    def _solve(self, solver: str, options: dict) -> str:
        """Solve; the status string (never raises on a solver failure)."""
        try:
            with warnings.catch_warnings():  # the status is reported, not printed
                warnings.simplefilter("ignore", UserWarning)
                self.problem.solve(solver=solver, **options)
        except self.cp.error.SolverError as exc:
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            return f"solver_error: {first}"
        return str(self.problem.status)


class InnerProblem(_Base):
    """The convex (d, x0) problem of one objective, compiled once; see the module docstring.

    ``solve()`` returns ``(status, d_mm, x0_um, duals)`` with ``duals[name]`` >= 0 the rate of
    improvement of the objective per unit relaxation of constraint ``name`` (scaled units).
    """

    def __init__(self, objective: str):
        super().__init__()
        cp, p, d, x0 = self.cp, self.p, self.d, self.x0
        self.objective = objective
        cons = {
            "stroke": p["h"] * cp.inv_pos(d) + x0 <= p["Lms"],
            "force": p["c"] * cp.square(d) <= p["Fmf"] + p["k"] * x0,
            "meter": d >= p["dmeter"],
            "fail_safe": x0 >= p["afs"] * cp.square(d),
            "seated": x0 >= p["ast"] * cp.square(d) + p["bst"],
            "x0_min": x0 >= p["x0lo"],
            "x0_max": x0 <= p["x0hi"],
            "d_min": d >= p["dmin"],
            "d_max": d <= p["dmax"],
        }
        if objective in ("stroke_margin", "min_qvr"):
            obj = p["L"] - p["h"] * cp.inv_pos(d) - x0
        elif objective == "force_margin":
            obj = p["F"] + p["k"] * x0 - p["c"] * cp.square(d)
        elif objective == "min_normalised_margin":
            t = cp.Variable(name="t")
            cons["norm_stroke"] = t <= 1 - p["hL"] * cp.inv_pos(d) - p["invL"] * x0
            cons["norm_force"] = t <= 1 + p["kF"] * x0 - p["cF"] * cp.square(d)
            cons["norm_meter"] = t <= 1 - p["h4"] * cp.power(d, -2)
            obj = t
        elif objective == "min_d":
            obj = -d
        else:
            raise ValueError(f"unknown objective {objective!r}")
        self.cons = cons
        self.problem = cp.Problem(cp.Maximize(obj), list(cons.values()))

    def solve(self, solver: str = "CLARABEL", options: dict | None = None):
        status = self._solve(solver, options or {})
        if status not in ("optimal", "optimal_inaccurate") or self.d.value is None:
            return status, math.nan, math.nan, {}
        duals = {}
        for name, c in self.cons.items():
            v = c.dual_value
            duals[name] = float(np.asarray(v).ravel()[0]) if v is not None else math.nan
        return status, float(self.d.value), float(self.x0.value), duals


class ElasticProblem(_Base):
    """Every constraint of :class:`InnerProblem` with a slack >= 0; minimise the normalised sum.

    Used only when no design meets the requirements, to name which constraint fails and by
    how much (slacks in the constraint's own scaled unit: µm, N or mm).
    """

    def __init__(self):
        super().__init__()
        cp, p, d, x0 = self.cp, self.p, self.d, self.x0
        self.s = {n: cp.Variable(nonneg=True, name=f"s_{n}") for n in INNER_CONSTRAINTS}
        s = self.s
        cons = [
            p["h"] * cp.inv_pos(d) + x0 <= p["Lms"] + s["stroke"],
            p["c"] * cp.square(d) <= p["Fmf"] + p["k"] * x0 + s["force"],
            d >= p["dmeter"] - s["meter"],
            x0 >= p["afs"] * cp.square(d) - s["fail_safe"],
            x0 >= p["ast"] * cp.square(d) + p["bst"] - s["seated"],
            x0 >= p["x0lo"] - s["x0_min"],
            x0 <= p["x0hi"] + s["x0_max"],
            d >= p["dmin"] - s["d_min"],
            d <= p["dmax"] + s["d_max"],
        ]
        # stroke and force carry the margin requirements: relax them first; the others (the
        # meter and fail-safe rules, the design space) only when the first two cannot help
        obj = (
            p["wL"] * s["stroke"]
            + p["wF"] * s["force"]
            + HARD_WEIGHT
            * (
                p["wL"] * (s["fail_safe"] + s["seated"] + s["x0_min"] + s["x0_max"])
                + p["wd"] * (s["meter"] + s["d_min"] + s["d_max"])
            )
        )
        self.problem = cp.Problem(cp.Minimize(obj), cons)

    def solve(self, solver: str = "CLARABEL", options: dict | None = None):
        status = self._solve(solver, options or {})
        if status not in ("optimal", "optimal_inaccurate") or self.d.value is None:
            return status, math.nan, math.nan, {}
        return (
            status,
            float(self.d.value),
            float(self.x0.value),
            {n: float(v.value) for n, v in self.s.items()},
        )
