"""optimise(): the exact best design of a study under requirements, and its Pareto front.

The simplified model of [1] separates: p_l, p_r, (q_v,r)_max and h = x_max·d depend on A_r0
alone (eqs 27–30). For one A_r0 and one bender the constraints (31)–(34) and the bounds on d
and x0 are convex in (d, x0), and so is each objective: :mod:`explorer.analysis.optimise.inner` solves
that problem with cvxpy, parametrised (DPP), compiled once and re-solved along A_r0 and across
the benders. The outer search is exact:

* the feasible set in (d, x0) only shrinks as h grows (h enters every constraint as h/d or
  √h), so each objective's optimal value is a non-increasing function of h, and the best A_r0
  is the one of least h in the allowed interval (h is unimodal in A_r0; its flat minimum lies
  near 0.175 mm² for the paper's main stage), found by bounded Brent search on the closed form;
* (q_v,r)_max grows monotonically with A_r0, so a requirement ``qvr_max <= q`` is the bound
  A_r0 <= A_q, found by Brent bisection on eq (30); below the least-h A_r0 the optimal value
  rises with A_r0, so "the least qvr_max at which the requirements hold" (objective
  ``min_qvr``) and the tie-break "least qvr_max among equally good designs" are bisections.

Every returned design is polished onto the constraints (x0 set exactly at the bound the
objective presses against) and re-checked with the design core's own
:func:`explorer.physics.constraints.evaluate_arrays`; a solver status other than ``optimal`` is kept in
the ``status`` column and in :attr:`OptimiseResult.warnings`, never swallowed.

References
----------
.. [1] P. Tamburrano et al., Energies 13(9) 2267, 2020. doi:10.3390/en13092267
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from explorer.analysis.designs.point import design_record, evaluate
from explorer.analysis.optimise.context import LPM, UM, Ctx, bisect_qvr, inner_problem, make_context
from explorer.analysis.optimise.explain import UNIT_TEXT, infeasible_answer, why_not_better
from explorer.analysis.optimise.front import PARETO_COLUMNS, front_table
from explorer.analysis.optimise.inner import INNER_CONSTRAINTS, InnerProblem
from explorer.analysis.optimise.outer import best_for_bender, front_rows, search
from explorer.analysis.survey.ranking import design_table
from explorer.core.errors import StudyError
from explorer.inputs.study.optimise import OBJECTIVES, OptimiseSpec, Requirements, parse_requirements
from explorer.inputs.study.requirements import study_requirements

__all__ = ["optimise", "OptimiseResult"]


@dataclass
class OptimiseResult:
    """What :func:`optimise` returns.

    Attributes
    ----------
    pareto : pandas.DataFrame
        One row per (bender, A_r0) of the front grid, :data:`PARETO_COLUMNS` (display units).
    optimum : dict
        The best design under the requirements: every output and margin of
        :func:`explorer.api.evaluate`, plus ``objective``, ``objective_value``, ``active``,
        ``sensitivities``, ``why_not_better``, ``status``; or, when nothing meets the
        requirements, ``feasible: False`` with ``message`` and ``violations``.
    feasible : bool
    warnings : list of str
        Solver statuses other than ``optimal``, and an optimum that floats open at null after
        motion or leaks more than the study's q_null_lpm requirement, one line each.
    """

    objective: str
    requirements: Requirements
    pareto: object
    optimum: dict
    feasible: bool
    warnings: list = field(default_factory=list)

    def to_frame(self):
        return self.pareto

    @property
    def message(self) -> str:
        return self.optimum.get("why_not_better") or self.optimum.get("message", "")

    def to_json_dict(self) -> dict:
        """``{"optimum": {...}, "pareto": [...]}`` (NaN -> None), the ``optimise --json`` output."""
        return {
            "optimum": _jsonable(self.optimum),
            "pareto": [_jsonable(r) for r in self.pareto.to_dict(orient="records")],
        }


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, (np.bool_, bool)):
        return bool(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    return obj


def _optimum_record(ctx: Ctx, inner: InnerProblem, best: dict) -> dict:
    study, obj = ctx.study, ctx.objective
    b = next(x for x in ctx.benders if x.name == best["bender"])
    rec = evaluate(study, A_r0=best["A_r0"], d=best["d"], bender=b, x0=best["x0"])
    if ctx.fail_safe != study.fail_safe:  # the requirement switches eq (34): re-check with it
        rec = design_record(
            design_table(ctx.stage, best["A_r0"], best["d"], [b], best["x0"], fail_safe=ctx.fail_safe).iloc[0]
        )
    unit = OBJECTIVES[obj][1]
    value = best["qvr_max"] * LPM if obj == "min_qvr" else best["value"]
    sens = _fd_sensitivities(ctx, inner, best, b)
    rec.update(
        {
            "objective": obj,
            "objective_value": value,
            "objective_unit": UNIT_TEXT[unit if obj != "min_qvr" else "lpm"],
            "active": best["active"],
            "status": best["status"],
            "requirements": ctx.reqs.describe(),
            "fail_safe": ctx.fail_safe,
            "seated_at_null": ctx.seated,
            "F_remnant_N": float(ctx.stage.F_remnant(b.F_b_max)),
            "duals": {c: best["duals"].get(c) for c in INNER_CONSTRAINTS},
            "sensitivities": sens,
        }
    )
    rec["why_not_better"] = why_not_better(ctx, best, rec, sens)
    return rec


def null_leakage_bound(study) -> float | None:
    """The tightest ``q_null_lpm`` max [L/min] among the study's requirements in force (defaults
    included), or None (none, or requirements that name a test the study does not run: those
    fail when the tests run, not here)."""
    try:
        reqs = study_requirements(study)
    except StudyError:
        return None
    bounds = [r.max for r in reqs if r.metric.startswith("q_null_lpm") and r.max is not None]
    return min(bounds) if bounds else None


def null_warnings(ctx: Ctx, rec: dict) -> list[str]:
    """Sentences for an optimum that floats open at null after motion (the hysteresis remnant
    force K_dv·|n| of eqs 23-24 with the pressure force on the seat beats k_rb·x0) or that leaks
    more than the study's q_null_lpm requirement (the simplified model's null leakage)."""
    out = []
    x_um, q = rec.get("x_null_um"), rec.get("q_null_lpm")
    if x_um is None or q is None or not (math.isfinite(x_um) and math.isfinite(q)):
        return out
    bound = null_leakage_bound(ctx.study)
    over = bound is not None and q > bound
    req = f" (requirement q_null_lpm <= {bound:g})" if bound is not None else ""
    if x_um > 0:
        out.append(
            f"the optimum floats {x_um:.3g} µm open at null after motion: the pressure force on the "
            f"seat plus the hysteresis remnant force K_dv·|n| = {rec['F_remnant_N']:.3g} N exceed "
            f"k_rb·x0, so it leaks {q:.3g} L/min per valve{req}; the fail-safe factor of eq (34) does "
            f"not cover the remnant force for small nozzles"
            + ("" if ctx.seated else "; set [optimise.requirements] seated_at_null = true")
        )
    elif over:
        out.append(
            f"the optimum is seated at null but leaks {q:.3g} L/min per valve through the seat "
            f"roughness (eqs 11, 14, 16){req}: a smaller nozzle or A_r0 leaks less"
        )
    return out


def _fd_sensitivities(ctx: Ctx, inner: InnerProblem, best: dict, b) -> dict:
    """Sensitivities of the whole optimum (outer search included) by re-solving the compiled
    problem with a perturbed bender (or qvr bound): central differences."""
    obj = ctx.objective

    def val(bb=None, A_q=None):
        bb = bb or b
        c2 = replace(ctx, benders=[bb], A_q=ctx.A_q if A_q is None else A_q)
        r = best_for_bender(c2, inner, bb, min(c2.A_hi, c2.A_q))
        if r is None:
            return math.nan
        return r["qvr_max"] * LPM if obj == "min_qvr" else r["value"]

    out = {}
    dL = 1e-3 * b.L_max  # 0.1 % steps: the value is smooth away from a kink
    out["per_um_L_max"] = (val(b.with_(L_max=b.L_max + dL)) - val(b.with_(L_max=b.L_max - dL))) / (
        2 * dL * UM
    )
    dF = 1e-3 * b.F_b_max
    out["per_N_F_b_max"] = (val(b.with_(F_b_max=b.F_b_max + dF)) - val(b.with_(F_b_max=b.F_b_max - dF))) / (
        2 * dF
    )
    if ctx.reqs.qvr_max is not None and ctx.A_q < ctx.A_hi and obj != "min_qvr":
        q = ctx.reqs.qvr_max
        dq = 1e-3 * q
        up = bisect_qvr(ctx, q + dq, ctx.A_lo, ctx.A_hi) if ctx.qvr(ctx.A_hi) > q + dq else ctx.A_hi
        dn = bisect_qvr(ctx, q - dq, ctx.A_lo, ctx.A_hi) if ctx.qvr(ctx.A_lo) <= q - dq else None
        if dn is not None:
            out["per_lpm_qvr_max"] = (val(A_q=up) - val(A_q=dn)) / (2 * dq * LPM)
    return out


def optimise(
    study,
    objective: str | None = None,
    requirements=None,
    *,
    points: int | None = None,
    solver: str | None = None,
    solver_options: dict | None = None,
) -> OptimiseResult:
    """The exact best design under requirements, and the Pareto front, of ``study``.

    Parameters
    ----------
    study : explorer.inputs.study.Study
        Its design space bounds d (and x0 when a range) and A_r0, its x0 rule switches the
        fail-safe bound (34), its benders are the catalog choice. ``study.optimise``
        (an :class:`OptimiseSpec`), when present, gives the defaults of the other arguments.
    objective : str, optional
        One of :data:`OBJECTIVES` (default ``"stroke_margin"``).
    requirements : Requirements or dict of unit strings, optional
        E.g. ``{"qvr_max": "1.0 L/min", "stroke_margin": "5 um"}``.
    points : int, optional
        A_r0 values of the front grid per bender (default 200), over the design space's A_r0 range.
    solver, solver_options
        cvxpy conic solver (default CLARABEL) and its options.

    Returns
    -------
    OptimiseResult
        Never raises for an infeasible request: ``feasible`` is False and ``optimum["message"]``
        names the requirement or constraint that cannot be met and by how much.
    """
    spec = getattr(study, "optimise", None)
    spec = spec if isinstance(spec, OptimiseSpec) else OptimiseSpec()
    objective = objective or spec.objective
    if objective not in OBJECTIVES:
        raise StudyError(f"objective {objective!r} is not allowed; choose one of {', '.join(OBJECTIVES)}")
    reqs = spec.reqs if requirements is None else parse_requirements(requirements, "requirements")
    points = spec.points if points is None else int(points)
    ctx = make_context(study, objective, reqs, (solver or spec.solver).upper(), solver_options)
    inner = inner_problem(objective, ctx.options)
    rows = front_rows(ctx, inner, points)
    best, _ = search(ctx, inner) if ctx.A_lo <= min(ctx.A_hi, ctx.A_q) else (None, [])
    if best is not None:
        rows.append(best)
    table = front_table(ctx, rows)
    if best is not None:
        table = table.iloc[:-1]
        optimum = _optimum_record(ctx, inner, best)
    else:
        optimum = infeasible_answer(ctx)
    table = table.sort_values(
        ["bender", "A_r0_mm2"],
        kind="stable",
        key=lambda s: s.map({b.name: i for i, b in enumerate(ctx.benders)}) if s.name == "bender" else s,
    ).reset_index(drop=True)
    bad = table[~table["status"].isin(["optimal", "no_operating_point", "infeasible"])]
    warnings = list(ctx.warnings)
    if len(bad):
        counts = bad["status"].value_counts()
        warnings.append(
            "solver status other than optimal on the front: "
            + ", ".join(f"{k} ×{v}" for k, v in counts.items())
        )
    if best is not None and best["status"] != "optimal":
        warnings.append(f"optimum: solver status {best['status']}")
    if best is not None:
        warnings.extend(null_warnings(ctx, optimum))
    optimum["warnings"] = warnings
    return OptimiseResult(objective, reqs, table[PARETO_COLUMNS], optimum, best is not None, warnings)
