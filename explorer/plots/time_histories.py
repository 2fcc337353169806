"""Time histories of the full transient model, like Figures 9-16 of Tamburrano et al.,
Energies 13 2267 (2020): demand and spool position, spool velocity, both piezo-valve
openings, both pilot pressures, piezo-valve flows.

Input is a :class:`explorer.physics.transient.system.TransientResult` or its ``to_frame()``
(columns with display units: t_ms, X_ref_mm, X_mm, v_mps, x_l_mm, x_r_mm, p_l_bar, p_r_bar,
qv_l_lpm, qv_r_lpm, ...).

For display each trace is decimated to at most ``max_points`` samples by keeping the smallest and
the largest value of each of ``max_points / 2`` equal time buckets (peaks, overshoot and ripple
stay visible; the full history stays in ``histories/`` and in the result), as float32.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from explorer.core.io import write_text_atomic
from explorer.plots.page import figure_block, page_html

__all__ = ["time_history_figure", "write_time_history_html", "decimate_minmax", "DISPLAY_POINTS"]

#: samples drawn per trace (a 40 ms test at the default 10 µs output step has 4001)
DISPLAY_POINTS = 1500

_LEFT = "#1f77b4"
_RIGHT = "#d62728"
_DEMAND = "#7f7f7f"

#: (row title, y-axis label, [(column, legend name, colour, dash)])
_PANELS = (
    (
        "Spool position",
        "X [mm]",
        [("X_ref_mm", "demand X_ref", _DEMAND, "dash"), ("X_mm", "spool X", "#2ca02c", None)],
    ),
    ("Spool velocity", "v [m/s]", [("v_mps", "spool velocity", "#9467bd", None)]),
    (
        "Piezo-valve openings",
        "x [mm]",
        [("x_l_mm", "left valve x_l", _LEFT, None), ("x_r_mm", "right valve x_r", _RIGHT, None)],
    ),
    (
        "Pilot pressures",
        "p [bar]",
        [("p_l_bar", "left p_l", _LEFT, None), ("p_r_bar", "right p_r", _RIGHT, None)],
    ),
    (
        "Piezo-valve flows",
        "q_v [L/min]",
        [("qv_l_lpm", "left q_v,l", _LEFT, None), ("qv_r_lpm", "right q_v,r", _RIGHT, None)],
    ),
)


def _frame(result_or_frame):
    if hasattr(result_or_frame, "to_frame"):
        return result_or_frame.to_frame()
    return result_or_frame


def decimate_minmax(x, y, max_points: int = DISPLAY_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """At most ``max_points`` samples of ``(x, y)`` for drawing: the first and last sample, and
    the smallest and largest y of each of ``max_points // 2 - 1`` equal-count buckets, in order
    (so every extreme of the signal is drawn). Returned as float32; NaN samples are dropped
    from the choice of extremes but kept when a bucket has nothing else."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    n = y.size
    if n <= max_points:
        return x.astype(np.float32), y.astype(np.float32)
    n_b = max(1, max_points // 2 - 1)
    edges = np.unique(np.linspace(1, n - 1, n_b + 1).round().astype(int))
    counts = np.diff(edges)
    seg = y[edges[0] : edges[-1]]
    bucket = np.repeat(np.arange(counts.size), counts)
    finite = np.isfinite(seg)
    starts = np.concatenate(([0], np.cumsum(counts)[:-1]))
    # stable sorts by (bucket, value): the first of each bucket is its first smallest (largest)
    # sample, as nanargmin (nanargmax) picks it; NaN sorts last, so an all-NaN bucket gives its first
    lo = np.lexsort((np.where(finite, seg, np.inf), bucket))[starts]
    hi = np.lexsort((np.where(finite, -seg, np.inf), bucket))[starts]
    keep = np.concatenate(([0, n - 1], edges[0] + lo, edges[0] + hi))
    idx = np.unique(keep)
    return x[idx].astype(np.float32), y[idx].astype(np.float32)


def time_history_figure(
    result_or_frame,
    title: str = "Full-model time history",
    *,
    x_max_mm: float | None = None,
    max_points: int = DISPLAY_POINTS,
) -> go.Figure:
    """Plotly figure with five stacked panels sharing the time axis [ms].

    ``x_max_mm``: draw the piezo-valve upper stop (the design's x_max) on the openings panel;
    taken from the result's parameters when a result is given. ``max_points``: samples drawn per
    trace (:func:`decimate_minmax`).
    """
    df = _frame(result_or_frame)
    if x_max_mm is None and hasattr(result_or_frame, "parameters"):
        x_max_mm = result_or_frame.parameters.get("design.x_max", None)
        x_max_mm = None if x_max_mm is None else x_max_mm * 1e3
    fig = make_subplots(
        rows=len(_PANELS),
        cols=1,
        shared_xaxes=True,
        vertical_spacing=0.035,
        subplot_titles=[p[0] for p in _PANELS],
    )
    t = df["t_ms"]
    for row, (_title, ylabel, traces) in enumerate(_PANELS, start=1):
        for col, name, color, dash in traces:
            if col not in df:
                continue
            tx, ty = decimate_minmax(t, df[col], max_points)
            fig.add_trace(
                go.Scatter(
                    x=tx,
                    y=ty,
                    name=name,
                    mode="lines",
                    line={"color": color, "dash": dash, "width": 1.6},
                    hovertemplate=f"t = %{{x:.3f}} ms<br>{name} = %{{y:.5g}}<extra></extra>",
                    legendgroup=str(row),
                ),
                row=row,
                col=1,
            )
        fig.update_yaxes(title_text=ylabel, row=row, col=1)
    if x_max_mm is not None:
        fig.add_hline(
            y=x_max_mm,
            line={"color": "#555", "dash": "dot", "width": 1},
            row=3,
            col=1,
            annotation_text="x_max",
            annotation_position="top left",
        )
    fig.update_xaxes(title_text="t [ms]", row=len(_PANELS), col=1)
    fig.update_layout(
        template="plotly_white",
        title={"text": title, "x": 0.01, "xanchor": "left"},
        height=230 * len(_PANELS),
        hovermode="x unified",
        margin={"l": 80, "r": 30, "t": 80, "b": 50},
        legend={"orientation": "v"},
    )
    return fig


def write_time_history_html(result_or_frame, path, title: str = "Full-model time history", **kw) -> Path:
    """Write :func:`time_history_figure` as a self-contained HTML file (plotly.js packed once,
    :mod:`explorer.plots.page`, so it renders offline) and return its path."""
    fig = time_history_figure(result_or_frame, title=title, **kw)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(path, page_html(title, figure_block(fig, "time-history")))
    return path
