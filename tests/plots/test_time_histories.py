"""Time histories of the full model (explorer.plots.time_histories): the figure and its page,
and decimation for display that keeps every extreme."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("plotly")

from explorer.physics.transient import StepTest, simulate  # noqa: E402
from explorer.physics.transient.paper import paper_system  # noqa: E402


@pytest.fixture(scope="module")
def result():
    r = simulate(paper_system(), StepTest(0.5e-3, hold_time=10e-3, zero_time=10e-3, repeats=1))
    assert r.success, r.message
    return r


def test_time_history_figure_and_html(result, tmp_path):
    from explorer.plots.time_histories import time_history_figure, write_time_history_html

    fig = time_history_figure(result, title="0.5 mm step")
    names = {tr.name for tr in fig.data}
    assert {
        "demand X_ref",
        "spool X",
        "left valve x_l",
        "right valve x_r",
        "left p_l",
        "right p_r",
        "left q_v,l",
        "right q_v,r",
        "spool velocity",
    } <= names
    assert len(fig.layout.annotations) >= 5  # five panel titles
    fig2 = time_history_figure(result.to_frame(), title="frame")
    assert len(fig2.data) == len(fig.data)
    path = write_time_history_html(result, tmp_path / "step.html")
    text = path.read_text(encoding="utf-8")
    # plotly.js inlined once, packed (about 2 MB; explorer.plots.page), no external script: renders offline
    assert '<script src="http' not in text and "<script src='http" not in text
    assert len(text) > 1_500_000 and text.count('id="explorer-plotlyjs"') == 1 and "Plotly.newPlot" in text


# ---- item 8: time histories decimated for display, extremes kept ----------------------------------


def test_time_history_decimation_keeps_every_extreme():
    from explorer.plots.time_histories import decimate_minmax

    t = np.linspace(0.0, 40.0, 4001)
    y = np.sin(2 * np.pi * t / 3.7) + 0.01 * np.cos(50 * t)
    y[1234] = 5.0  # a one-sample spike
    tx, ty = decimate_minmax(t, y, 1500)
    assert len(tx) <= 1500 and ty.dtype == np.float32
    assert ty.max() == pytest.approx(5.0) and ty.min() == pytest.approx(y.min(), rel=1e-6)
    assert np.all(np.diff(tx) > 0) and tx[0] == 0.0 and tx[-1] == pytest.approx(40.0)
