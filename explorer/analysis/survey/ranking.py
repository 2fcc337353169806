"""Ranking of feasible designs: Pareto layers on (pilot flow (q_v,r)_max lower, stroke margin
higher), never a hidden weighted score.

``pareto_rank`` 1 is the non-dominated front; rank 2 is the front once rank 1 is removed, and so
on. Within the same rank, rows are ordered by (q_v,r)_max ascending, stroke margin descending,
force margin descending, then A_r0, d, x0 and the bender's catalog order: the order is
deterministic whatever the grid or the backend.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from explorer.analysis.designs.point import design_columns
from explorer.core.columns import DESIGN_CORE_COLUMNS
from explorer.core.jit import lazy_njit
from explorer.physics.constraints import Stage

__all__ = ["pareto_rank", "order_designs", "design_table", "TABLE_COLUMNS"]


@lazy_njit(cache=True)
def _pareto_rank_sorted(f1, f2):
    """Pareto layer of points sorted by (f1, f2) ascending, both minimised; O(n log n)."""
    n = f1.size
    rank = np.empty(n, dtype=np.int64)
    front_min = np.empty(n, dtype=np.float64)  # smallest f2 in each front so far (ascending)
    nfronts = 0
    for i in range(n):
        if i > 0 and f1[i] == f1[i - 1] and f2[i] == f2[i - 1]:
            rank[i] = rank[i - 1]  # identical objectives: same layer
            continue
        k = np.searchsorted(front_min[:nfronts], f2[i], side="right")
        if k == nfronts:
            nfronts += 1
        front_min[k] = f2[i]
        rank[i] = k + 1
    return rank


def pareto_rank(minimise_1, minimise_2) -> np.ndarray:
    """Pareto layer (1 = non-dominated) of each point, both objectives minimised.

    A point dominates another when it is no worse in both objectives and better in one;
    points with identical objectives share a layer.
    """
    f1 = np.asarray(minimise_1, dtype=float)
    f2 = np.asarray(minimise_2, dtype=float)
    if f1.size == 0:
        return np.empty(0, dtype=np.int64)
    order = np.lexsort((f2, f1))
    ranks = np.empty(f1.size, dtype=np.int64)
    ranks[order] = _pareto_rank_sorted(f1[order], f2[order])
    return ranks


def order_designs(rank, qvr_max, stroke_margin, force_margin, A_r0, d, x0, bender_index) -> np.ndarray:
    """Indices that sort designs best first (see the module docstring for the tie-breaks)."""
    return np.lexsort(
        (bender_index, x0, d, A_r0, -np.asarray(force_margin), -np.asarray(stroke_margin), qvr_max, rank)
    )


#: public columns of a design table, in order
TABLE_COLUMNS = [
    "rank",
    "pareto_rank",
    *DESIGN_CORE_COLUMNS,
    "x_null_um",
    "p_l_bar",
    "p_r_bar",
    "F_flow0_N",
    "x0_failsafe_mm",
    "x0_seated_mm",
    "seat_margin",
    "Q_max_lpm",
    "L_max_um",
    "F_b_max_N",
    "k_rb_N_per_um",
    "g_operating_point",
    "g_stroke",
    "g_force",
    "g_meter",
    "g_fail_safe",
    "feasible",
    "violated",
]


def design_table(stage: Stage, A_r0, d, benders, x0, *, fail_safe: bool):
    """A pandas table of designs (one row per element of the broadcast inputs), display units.

    ``benders`` is a sequence of :class:`explorer.physics.params.Bender`, one per design.
    """
    return pd.DataFrame(design_columns(stage, A_r0, d, benders, x0, fail_safe=fail_safe))
