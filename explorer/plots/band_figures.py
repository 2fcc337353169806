"""The band of a design's step responses over the unknown parameters: for each step
test the spool position at the nominal point, the envelope (lowest and highest X(t)) over the
Sobol sample of :mod:`explorer.analysis.control.bands` and the demand; and the band table of the confirmed
designs, each metric as ``nominal [min, max]``.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import plotly.graph_objects as go
from plotly.subplots import make_subplots

__all__ = ["band_figure", "band_summary_table", "SUMMARY_METRICS"]

#: metrics of the band summary table (each at every test that reports it)
SUMMARY_METRICS = (
    "rise_time_ms",
    "overshoot_pct",
    "settling_time_ms",
    "hold_ripple_um",
    "steady_state_error_um",
    "q_null_lpm",
    "x_open_max_mm",
    "phase_lag_deg",
)

_BAND = "rgba(44, 160, 44, 0.25)"
_LINE = "#2ca02c"
_DEMAND = "#7f7f7f"


def _panel_title(label: str) -> str:
    """A panel's title from its test label: "0.5mm step", "50Hz sine"."""
    return f"{label} sine" if str(label).endswith("Hz") else f"{label} step"


def band_figure(result, title: str = "", steps: dict | None = None) -> go.Figure:
    """Figure of :class:`explorer.analysis.control.bands.BandResult` ``result``: one panel per step test with an
    envelope. ``steps``: label -> step [m] for the demand line (optional)."""
    labels = [lab for lab in result.envelopes]
    fig = make_subplots(
        rows=1,
        cols=max(len(labels), 1),
        subplot_titles=[_panel_title(lab) for lab in labels],
        shared_yaxes=False,
    )
    for j, lab in enumerate(labels, start=1):
        env = result.envelopes[lab]
        t = np.asarray(env["t"]) * 1e3
        lo = np.asarray(env["min"]) * 1e3
        hi = np.asarray(env["max"]) * 1e3
        nom = np.asarray(env["nominal"]) * 1e3
        show = j == 1
        fig.add_trace(
            go.Scatter(
                x=t,
                y=hi,
                mode="lines",
                line={"width": 0},
                hoverinfo="skip",
                showlegend=False,
                legendgroup="band",
            ),
            row=1,
            col=j,
        )
        fig.add_trace(
            go.Scatter(
                x=t,
                y=lo,
                mode="lines",
                line={"width": 0},
                fill="tonexty",
                fillcolor=_BAND,
                name=f"band over the unknowns ({len(result.sample)} Sobol points + nominal)",
                legendgroup="band",
                showlegend=show,
            ),
            row=1,
            col=j,
        )
        fig.add_trace(
            go.Scatter(
                x=t,
                y=nom,
                mode="lines",
                line={"color": _LINE},
                name="nominal X",
                legendgroup="nominal",
                showlegend=show,
            ),
            row=1,
            col=j,
        )
        if steps and lab in steps:
            fig.add_hline(y=steps[lab] * 1e3, line={"color": _DEMAND, "dash": "dash"}, row=1, col=j)
        fig.update_xaxes(title_text="t [ms]", row=1, col=j)
    fig.update_yaxes(title_text="X [mm]", row=1, col=1)
    fig.update_layout(
        title=title, height=360, margin={"t": 70, "b": 40}, legend={"orientation": "h", "y": -0.25}
    )
    return fig


def _fmt(v) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "NaN"
    if isinstance(v, float) and math.isinf(v):
        return "never"
    return f"{v:.4g}"


def band_summary_table(bands: dict, confirmed: pd.DataFrame | None = None) -> pd.DataFrame:
    """One row per confirmed design (rank, bender), one column per ``<metric>_at_<test>`` of
    :data:`SUMMARY_METRICS`, each cell ``nominal [min, max]`` (``never``: a sample point where
    the set point was never reached or the spool never settled)."""
    rows = []
    bender = (
        dict(zip(confirmed["rank"], confirmed["bender"])) if confirmed is not None and len(confirmed) else {}
    )
    for rank, br in bands.items():
        row = {"rank": rank, "bender": bender.get(rank, "")}
        for b in br.bands:
            if b.metric in SUMMARY_METRICS:
                row[f"{b.metric}_at_{b.test}"] = f"{_fmt(b.nominal)} [{_fmt(b.min)}, {_fmt(b.max)}]"
        rows.append(row)
    return pd.DataFrame(rows)
