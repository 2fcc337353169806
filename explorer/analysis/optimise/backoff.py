"""A robust objective for the optimiser: tolerance back-off of the constraints.

Each margin the optimiser keeps is backed off by its own spread under the study's
``[tolerances]``: the stroke (31) and force (32) constraints are required to hold with a margin
equal to the nominal margin minus its 5th percentile over the tolerance samples, measured at the
design itself. The spread depends on the design (the L_max spread is relative to the bender's
stroke, the x_max spread to x_max), so the back-off is found by fixed-point iteration per
bender: solve the exact optimum (:func:`explorer.analysis.optimise.optimise`, restricted to that bender)
with the current back-off, measure the spread of its margins over the samples
(:func:`explorer.analysis.robust.tolerances.yield_arrays`), set the back-off to it, and repeat until it moves by
less than :data:`BACKOFF_TOL`. The result's 5th-percentile margins are then >= the study's
requirements (to that tolerance): the best design of each bender whose margins survive the
tolerances, and the best of those (the largest 5th-percentile objective margin; for the other
objectives their nominal value, ties to the least pilot flow).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from explorer.analysis.optimise.optimiser import optimise
from explorer.analysis.robust.tolerances import study_tolerances, yield_arrays
from explorer.core.units import DISPLAY_FACTOR
from explorer.inputs.study.optimise import Requirements

__all__ = ["optimise_robust", "RobustOptimum", "BACKOFF_TOL", "MAX_ITERATIONS", "ROBUST_COLUMNS"]

#: columns of :attr:`RobustOptimum.per_bender`
ROBUST_COLUMNS = [
    "bender",
    "feasible",
    "A_r0_mm2",
    "d_mm",
    "x0_mm",
    "x_max_mm",
    "qvr_max_lpm",
    "stroke_margin_um",
    "stroke_margin_p05_um",
    "backoff_stroke_um",
    "force_margin_N",
    "force_margin_p05_N",
    "backoff_force_N",
    "yield",
    "active",
    "iterations",
    "converged",
    "message",
]

F = DISPLAY_FACTOR

#: the back-off iteration stops when the stroke back-off moves by less than this [m] and the force
#: back-off by less than this times 1 N/µm
BACKOFF_TOL = 0.1e-6
#: at most this many exact solves per bender
MAX_ITERATIONS = 6


@dataclass
class RobustOptimum:
    """What :func:`optimise_robust` returns: the best robust design (``optimum``, a record in
    display units, None when no bender has one) and one row per bender (``per_bender``)."""

    objective: str
    optimum: dict | None
    per_bender: pd.DataFrame
    warnings: list = field(default_factory=list)

    @property
    def feasible(self) -> bool:
        return self.optimum is not None

    @property
    def message(self) -> str:
        if self.optimum is None:
            return (
                "no bender keeps its stroke and force margins under the tolerances with the study's "
                "requirements: " + "; ".join(f"{r.bender}: {r.message}" for r in self.per_bender.itertuples())
            )
        o = self.optimum
        return (
            f"{o['bender']} at A_r0 = {o['A_r0_mm2']:.4g} mm², d = {o['d_mm']:.4g} mm, x0 = {o['x0_mm']:.4g} mm: "
            f"stroke margin {o['stroke_margin_um']:.3g} µm nominal, {o['stroke_margin_p05_um']:.3g} µm at the 5th "
            f"percentile (back-off {o['backoff_stroke_um']:.3g} µm), force margin {o['force_margin_N']:.3g} N "
            f"({o['force_margin_p05_N']:.3g} N at the 5th percentile), yield {o['yield']:.1%}, qvr_max "
            f"{o['qvr_max_lpm']:.4g} L/min"
        )


def _spread(study, tol, benders, o) -> tuple[float, float, dict]:
    idx = [b.name for b in benders].index(o["bender"])
    y = yield_arrays(
        study.stage(),
        benders,
        [o["A_r0_mm2"] / F["mm2"]],
        [o["d_mm"] / F["mm"]],
        [idx],
        [o["x0_mm"] / F["mm"]],
        tol,
        fail_safe=study.fail_safe,
    )
    sm05, fm05 = float(y["stroke_margin_p05"][0]), float(y["force_margin_p05"][0])
    return (
        o["stroke_margin_um"] / F["um"] - sm05,
        o["force_margin_N"] - fm05,
        {"stroke_margin_p05_um": sm05 * F["um"], "force_margin_p05_N": fm05, "yield": float(y["yield"][0])},
    )


def optimise_robust(study, objective: str | None = None, *, points: int = 2) -> RobustOptimum:
    """The exact optimum of ``study`` with each constraint backed off by its spread under the
    study's tolerances (see module docstring). ``objective``: as :func:`explorer.analysis.optimise.optimise`."""
    spec = study.optimise
    base = spec.reqs if spec is not None else None
    if base is None:
        base = Requirements()
    objective = objective or (spec.objective if spec is not None else "stroke_margin")
    tol = study_tolerances(study)
    benders = list(study.catalog)
    names = list(base.benders) if base.benders is not None else list(study.benders.names)
    rows, warnings = [], []
    for name in names:
        bs, bf, rec, msg, it, converged = 0.0, 0.0, None, "", 0, False
        for it in range(1, MAX_ITERATIONS + 1):
            reqs = dataclasses.replace(
                base,
                benders=(name,),
                stroke_margin=base.stroke_margin + bs,
                force_margin=base.force_margin + bf,
            )
            o = optimise(study, objective, reqs, points=points)
            if not o.feasible:
                rec, msg = None, o.optimum.get("message", "infeasible")
                break
            rec = dict(o.optimum)
            s, f, stats = _spread(study, tol, benders, rec)
            rec.update(stats)
            s, f = max(s, 0.0), max(f, 0.0)
            moved = abs(s - bs) > BACKOFF_TOL or abs(f - bf) > BACKOFF_TOL * 1e6
            bs, bf = s, f
            if not moved:
                converged = True
                break
        if rec is not None and not converged:
            warnings.append(f"{name}: back-off not converged in {MAX_ITERATIONS} solves")
        row = {
            "bender": name,
            "feasible": rec is not None,
            "iterations": it,
            "converged": converged,
            "backoff_stroke_um": bs * F["um"],
            "backoff_force_N": bf,
            "message": msg,
        }
        if rec is not None:
            row.update(
                {
                    k: rec.get(k)
                    for k in (
                        "A_r0_mm2",
                        "d_mm",
                        "x0_mm",
                        "x_max_mm",
                        "qvr_max_lpm",
                        "stroke_margin_um",
                        "force_margin_N",
                        "stroke_margin_p05_um",
                        "force_margin_p05_N",
                        "yield",
                        "active",
                    )
                }
            )
        rows.append(row)
    table = pd.DataFrame(rows).reindex(columns=ROBUST_COLUMNS)
    ok = [r for r in rows if r["feasible"]]
    best = None
    if ok:
        if objective == "stroke_margin":
            key = lambda r: (-r["stroke_margin_p05_um"], r["qvr_max_lpm"])  # noqa: E731
        elif objective == "force_margin":
            key = lambda r: (-r["force_margin_p05_N"], r["qvr_max_lpm"])  # noqa: E731
        elif objective in ("min_qvr",):
            key = lambda r: (r["qvr_max_lpm"], -r["stroke_margin_p05_um"])  # noqa: E731
        else:
            key = lambda r: (-r["yield"], r["qvr_max_lpm"])  # noqa: E731
        best = dict(min(ok, key=key))
        for k, v in list(best.items()):
            if isinstance(v, (np.floating,)):
                best[k] = float(v)
            if isinstance(best[k], float) and not math.isfinite(best[k]):
                best[k] = None
    return RobustOptimum(objective, best, table, warnings)
