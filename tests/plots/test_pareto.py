"""The Pareto plot (explorer.plots.pareto): one trace per bender, the front drawn in order along
the front with dominated points apart, the non-dominated set."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("plotly")

from explorer.plots import pareto  # noqa: E402

# ---- Pareto plot -------------------------------------------------------------------------------


def test_pareto_from_result_one_trace_per_bender(result):
    fig = pareto.pareto_figure(result)
    front = result.ranked[result.ranked["pareto_rank"] == 1]
    traces = [t for t in fig.data if not t.name.startswith("dominated")]
    assert sorted(t.name for t in traces) == sorted(set(front["bender"]))
    assert sum(len(t.x) for t in traces) == len(front)
    assert "A_r0" in traces[0].hovertemplate and "d = " in traces[0].hovertemplate
    assert fig.layout.xaxis.title.text.endswith("[µm]") and fig.layout.yaxis.title.text.endswith("[L/min]")


def test_pareto_from_an_optimiser_table():
    import pandas as pd

    df = pd.DataFrame(
        {
            "bender": ["CMBR08", "CMBR08", "CMBR05"],
            "qvr_max_lpm": [1.18, 1.2, 1.19],
            "stroke_margin_um": [2.0, 14.0, 5.0],
            "d_mm": [0.8, 0.76, 0.7],
            "A_r0_mm2": [0.0875, 0.11, 0.1],
            "x0_mm": [0.037, 0.033, 0.05],
        }
    )
    fig = pareto.pareto_figure(pareto=df)
    assert [t.name for t in fig.data] == ["CMBR05", "CMBR08"]
    assert list(fig.data[1].x) == [2.0, 14.0]
    assert "x0 = " in fig.data[0].hovertemplate
    # an optimiser's grid: infeasible rows left out, rows off the front drawn smaller
    grid = pd.concat(
        [
            df.assign(feasible=True, on_front=[True, False, True]),
            df.head(1).assign(feasible=False, on_front=False, stroke_margin_um=float("nan")),
        ]
    )
    fig2 = pareto.pareto_figure(pareto=grid)
    assert [len(t.x) for t in fig2.data] == [1, 2]
    assert list(fig2.data[1].marker.size) == [10, 5]
    with pytest.raises(ValueError, match="A_r0_mm2"):
        pareto.pareto_figure(pareto=df.drop(columns="A_r0_mm2"))
    with pytest.raises(ValueError):
        pareto.pareto_figure()


# ---- item 7: the Pareto plot along the front ---------------------------------------------------


def test_pareto_front_is_drawn_in_order_along_the_front_with_dominated_points_apart():
    """An optimiser's per-bender table rises then falls (more pilot flow, less margin past the
    best point): the line joins the rising branch in qvr order, the falling branch is markers."""
    import pandas as pd

    q = [1.30, 1.18, 1.25, 1.35, 1.20]
    m = [18.0, 2.0, 19.0, 17.0, 16.0]
    df = pd.DataFrame(
        {"bender": "CMBR08", "qvr_max_lpm": q, "stroke_margin_um": m, "d_mm": 0.8, "A_r0_mm2": 0.1}
    )
    fig = pareto.pareto_figure(pareto=df)
    line = [t for t in fig.data if "lines" in t.mode]
    assert len(line) == 1
    assert list(line[0].y) == [1.18, 1.20, 1.25] and list(line[0].x) == [2.0, 16.0, 19.0]
    dots = [t for t in fig.data if t.mode == "markers"]
    assert sorted(dots[0].x) == [17.0, 18.0] and dots[0].legendgroup == "CMBR08"


def test_front_order_is_the_non_dominated_set():
    rng = np.random.default_rng(1)
    q, m = rng.random(300), rng.random(300)
    on, off = pareto.front_order(q, m)
    # brute force: a point is dominated when another has no more flow and more margin (or less
    # flow and no less margin)
    dominated = {
        i
        for i in range(300)
        for j in range(300)
        if (q[j] <= q[i] and m[j] > m[i]) or (q[j] < q[i] and m[j] >= m[i])
    }
    assert set(on) == set(range(300)) - dominated and set(off) == dominated
    assert np.all(np.diff(q[on]) > 0) and np.all(np.diff(m[on]) > 0)
