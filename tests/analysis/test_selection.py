"""Distinct candidates (explorer.analysis.robust.selection)."""

from __future__ import annotations

import pandas as pd

from explorer.analysis.robust.selection import design_distance, select_distinct


def test_neighbouring_grid_points_are_not_distinct():
    t = pd.DataFrame(
        {
            "bender": ["CMBR08"] * 3 + ["CMBR07"],
            "A_r0_mm2": [0.1, 0.1025, 0.3, 0.1],
            "d_mm": [0.8, 0.8, 1.2, 0.8],
            "x0_mm": [0.03, 0.03, 0.07, 0.08],
            "robust_rank": [1, 1, 1, 1],
            "qvr_max_lpm": [1.18, 1.181, 1.3, 1.2],
            "stroke_margin_p05_um": [1.0, 1.1, 9.0, 3.0],
        }
    )
    spans = [0.35, 1.2, 0.1]
    assert design_distance(t, 0, 1, spans) < 0.05 < design_distance(t, 0, 2, spans)
    assert design_distance(t, 0, 3, spans) >= 1.0  # another bender
    chosen = select_distinct(t, 4, 0.05, spans=spans)
    assert not {0, 1} <= set(chosen) and 3 in chosen
