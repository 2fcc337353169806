"""Draws docs/figures/controller_structures_0p7mm.html: the paper design's 0.7 mm step (three
repeats, the paper's gains) under each controller structure, position and error at hold, and
checks the drawing against the hold ripple read off its own traces."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import plotly.graph_objects as go
from helpers.paths import ROOT
from plotly.subplots import make_subplots

from explorer.physics.transient.benches import StepTest
from explorer.physics.transient.model_params import STRUCTURES
from explorer.physics.transient.paper import paper_system
from explorer.physics.transient.system import simulate
from explorer.plots.page import figure_block, page_html, unpack

FIGURE = ROOT / "docs" / "figures" / "controller_structures_0p7mm.html"
TEST = StepTest(step=0.7e-3)


def _ripple_of_trace(t, X, test):
    """Peak to peak [um] of X over the last 5 ms of each hold, the worst repeat."""
    out = []
    for k in range(test.repeats):
        t_end = test.t_start + k * (test.hold_time + test.zero_time) + test.hold_time
        win = (t > t_end - 5e-3) & (t <= t_end)
        out.append((X[win].max() - X[win].min()) * 1e6)
    return max(out)


def draw(path: Path = FIGURE) -> dict:
    fig = make_subplots(
        rows=2,
        cols=1,
        shared_xaxes=True,
        vertical_spacing=0.06,
        subplot_titles=("spool position X [mm]", "error X - X_ref [um] (clipped to +-60 um)"),
    )
    ripples = {}
    for st in STRUCTURES:
        res = simulate(paper_system(controller__structure=st), TEST)
        h = res.history()
        t_ms = h["t"] * 1e3
        ripples[st] = _ripple_of_trace(h["t"], h["X"], TEST)
        m = res.metrics
        name = (
            f"{st}: ripple {m['hold_ripple_um_worst']:.3g} um, settling "
            f"{m['settling_time_ms_worst']:.3g} ms, q_null {m['q_null_lpm_worst']:.3g} L/min (worst repeat)"
        )
        k = slice(None, None, 4)  # 40 us: 90 points a period of the 270 Hz hunting
        fig.add_trace(go.Scatter(x=t_ms[k], y=h["X"][k] * 1e3, name=name, legendgroup=st), row=1, col=1)
        fig.add_trace(
            go.Scatter(
                x=t_ms[k], y=np.clip(h["e"][k] * 1e6, -60, 60), name=st, legendgroup=st, showlegend=False
            ),
            row=2,
            col=1,
        )
    fig.update_xaxes(title_text="t [ms]", row=2, col=1)
    fig.update_layout(
        title="Paper design (A_r0 0.1 mm^2, d 1 mm, CMBR08), 0.7 mm step, paper gains: each controller structure",
        height=800,
        legend={"font": {"size": 10}},
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(page_html("Controller structures, 0.7 mm step", figure_block(fig, "structures")))
    return ripples


def test_figure_of_the_structures_on_the_paper_step():
    ripples = draw()
    text = FIGURE.read_text()
    packed = re.search(r'class="explorer-figure" data-div="structures">([^<]+)</script>', text).group(1)
    figure_json = json.loads(unpack(packed))
    names = {tr.get("legendgroup") for tr in figure_json["data"]}
    assert names == set(STRUCTURES)
    # the drawing shows what the docs say: the plain PID hunts at hold, conditional integration holds
    assert ripples["pid"] > 40.0 and ripples["pid+ci"] < 10.0
