"""The public table of the front grid (``pareto.csv``), every row re-checked by the design core."""

from __future__ import annotations

import numpy as np
import pandas as pd

from explorer.analysis.optimise.context import LPM, MM, MM2, UM, Ctx
from explorer.analysis.optimise.explain import diagnose
from explorer.analysis.optimise.inner import INNER_CONSTRAINTS
from explorer.physics.constraints import evaluate_arrays, violated_names

__all__ = ["PARETO_COLUMNS", "front_table"]


#: public columns of ``pareto.csv`` (the original contract first; add freely, do not rename)
PARETO_COLUMNS = [
    "bender",
    "A_r0_mm2",
    "qvr_max_lpm",
    "d_mm",
    "x0_mm",
    "x_max_mm",
    "stroke_margin_um",
    "force_margin_N",
    "active",
    "meter_ratio",
    "q_null_lpm",
    "x_null_um",
    "objective",
    "objective_value",
    "on_front",
    "meets_requirements",
    "feasible",
    "violated",
    "status",
    *[f"dual_{c}" for c in INNER_CONSTRAINTS],
    "sens_L_max",
    "sens_F_b_max",
    "sens_qvr_max",
]


def front_table(ctx: Ctx, rows: list[dict]):
    """The public table of a list of point rows (display units), checked by the design core."""
    obj = ctx.objective
    n = len(rows)
    cat = {b.name: b for b in ctx.study.catalog}
    benders = [cat[r["bender"]] for r in rows]
    A = np.array([r["A_r0"] for r in rows], dtype=float)
    d = np.array([r["d"] for r in rows], dtype=float)
    x0 = np.array([r["x0"] for r in rows], dtype=float)
    L = np.array([b.L_max for b in benders], dtype=float)
    Fb = np.array([b.F_b_max for b in benders], dtype=float)
    K = np.array([b.k_rb for b in benders], dtype=float)
    with np.errstate(invalid="ignore"):
        o = evaluate_arrays(
            ctx.stage,
            A,
            np.where(np.isfinite(d), d, 1.0),
            L,
            Fb,
            K,
            np.where(np.isfinite(x0), x0, 0.0),
            fail_safe=ctx.fail_safe,
        )
    solved = np.isfinite(d)
    nan = np.full(n, np.nan)
    pick = lambda v: np.where(solved, v, nan)  # noqa: E731
    r = ctx.reqs
    meets = (
        solved
        & o["feasible"]
        & (o["stroke_margin"] >= r.stroke_margin)
        & (o["force_margin"] >= r.force_margin)
    )
    if r.qvr_max is not None:
        meets &= o["qvr_max"] <= r.qvr_max
    if ctx.seated:
        meets &= o["x_null"] == 0.0
    value = np.array([row.get("value", np.nan) for row in rows], dtype=float)
    table = pd.DataFrame(
        {
            "bender": [row["bender"] for row in rows],
            "A_r0_mm2": A * MM2,
            "qvr_max_lpm": o["qvr_max"] * LPM,
            "d_mm": d * MM,
            "x0_mm": x0 * MM,
            "x_max_mm": pick(o["x_max"]) * MM,
            "stroke_margin_um": pick(o["stroke_margin"]) * UM,
            "force_margin_N": pick(o["force_margin"]),
            "active": [row["active"] if row["ok"] else "" for row in rows],
            "meter_ratio": pick(o["meter_ratio"]),
            "q_null_lpm": pick(o["q_null"]) * LPM,  # per valve at null after motion (floating or seated)
            "x_null_um": pick(o["x_null"]) * UM,  # its opening there, 0 when seated
            "objective": obj,
            "objective_value": value,
            "on_front": False,
            "meets_requirements": meets,
            "feasible": solved & o["feasible"],
            "violated": np.where(
                solved,
                violated_names(o["violated_bits"]),
                [diagnose(ctx, row, cat[row["bender"]]) for row in rows],
            ),
            "status": [row["status"] for row in rows],
        }
    )
    for c in INNER_CONSTRAINTS:
        table[f"dual_{c}"] = [row["duals"].get(c, np.nan) for row in rows]
    for c in ("sens_L_max", "sens_F_b_max", "sens_qvr_max"):
        table[c] = [row.get(c, np.nan) for row in rows]
    # the front: per bender, points not dominated in (qvr_max lower, objective better)
    score = np.where(meets, value if obj != "min_d" else -value, -np.inf)
    on = np.zeros(n, dtype=bool)
    for name in dict.fromkeys(table["bender"]):
        idx = np.flatnonzero(table["bender"].to_numpy() == name)
        idx = idx[np.argsort(table["qvr_max_lpm"].to_numpy()[idx], kind="stable")]
        best = -np.inf
        for i in idx:
            if np.isfinite(score[i]) and score[i] > best:
                on[i], best = True, score[i]
    table["on_front"] = on
    return table
