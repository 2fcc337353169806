"""A study's design space swept and ranked through the simplified model: :func:`run_study` and
its :class:`StudyResult` (the ranked feasible designs, best first, display units).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from explorer.analysis.designs.point import Design
from explorer.analysis.survey.grid_sweep import SweepResult, sweep
from explorer.analysis.survey.ranking import TABLE_COLUMNS, design_table, order_designs, pareto_rank
from explorer.core.units import DISPLAY_FACTOR
from explorer.inputs.study import Study

__all__ = ["StudyResult", "run_study", "rank_sweep"]


@dataclass
class StudyResult:
    """What :func:`run_study` returns: the ranked feasible designs and the sweep's counts."""

    study: Study
    ranked: object  # pandas DataFrame, best first, display units
    sweep: SweepResult

    @property
    def top(self):
        """The study's ``top_k`` best designs."""
        return self.ranked.head(self.study.ranking.top_k)

    def designs(self, k: int | None = None) -> list[Design]:
        """The best ``k`` (default top_k) designs as :class:`Design` objects (SI)."""
        k = self.study.ranking.top_k if k is None else k
        rows = self.ranked.head(k)
        return [
            Design(
                r.A_r0_mm2 / DISPLAY_FACTOR["mm2"],
                r.d_mm / DISPLAY_FACTOR["mm"],
                self.study.catalog[r.bender],
                r.x0_mm / DISPLAY_FACTOR["mm"],
            )
            for r in rows.itertuples()
        ]

    def summary(self) -> dict:
        sw = self.sweep
        return {
            "study": self.study.name,
            "points": sw.n_points,
            "feasible": sw.n_feasible,
            "violations": dict(sw.violation_counts),
            "ranked_rows": len(self.ranked),
            "pareto_front": int((self.ranked["pareto_rank"] == 1).sum()) if len(self.ranked) else 0,
        }

    def to_frame(self):
        return self.ranked


def rank_sweep(study: Study, sw: SweepResult):
    """The ranked table of a sweep's feasible points (at most ``ranking.keep`` rows)."""
    g = sw.grid
    a, j, k, b = sw.unravel(sw.feasible_index)
    qvr = g.qvr_max[a]
    rank = pareto_rank(qvr, -sw.stroke_margin)
    # force margin for the tie-break only
    x0 = sw.x0
    fm = g.F_b_max[b] + g.k_rb[b] * x0 - g.F_flow0[j]
    order = order_designs(rank, qvr, sw.stroke_margin, fm, g.A_r0[a], g.d[j], x0, b)
    keep = order[: study.ranking.keep]
    benders = list(study.benders)
    table = design_table(
        study.stage(),
        g.A_r0[a[keep]],
        g.d[j[keep]],
        [benders[i] for i in b[keep]],
        x0[keep],
        fail_safe=study.fail_safe,
    )
    table.insert(0, "pareto_rank", rank[keep])
    table.insert(0, "rank", np.arange(1, len(keep) + 1))
    return table[TABLE_COLUMNS].reset_index(drop=True)


def run_study(study: Study) -> StudyResult:
    """Sweep the study's design space and rank the feasible designs."""
    sw = sweep(study)
    return StudyResult(study, rank_sweep(study, sw), sw)
