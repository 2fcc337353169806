"""Pareto plot of the ranked designs: largest pilot flow (q_v,r)max (lower is better) against
stroke margin L_max − x_max − x0 (higher is better), one trace per bender.

The front comes from a study result (``result.ranked`` rows with ``pareto_rank == 1``) or from an
optimiser's Pareto table with the columns ``bender, qvr_max_lpm, stroke_margin_um, d_mm,
A_r0_mm2`` (more columns, such as ``x0_mm`` or ``force_margin_N``, are shown on hover; rows with
``feasible`` false are left out, and rows with ``on_front`` false are drawn smaller).

Each bender's front is drawn as a line in order along the front, by increasing (q_v,r)max: the
non-dominated points of that bender (each has more stroke margin than every point of less
flow), so the line rises monotonically in both coordinates. The bender's dominated points (an
optimiser's falling branch, where more pilot flow buys less margin) are drawn apart, as open
markers without a line.
"""

from __future__ import annotations

import numpy as np
import plotly.graph_objects as go

from explorer.plots._style import base_layout, bender_colors

__all__ = ["pareto_figure", "PARETO_COLUMNS", "front_order"]

#: columns a Pareto table must have
PARETO_COLUMNS = ("bender", "qvr_max_lpm", "stroke_margin_um", "d_mm", "A_r0_mm2")

#: optional columns shown on hover when present: column -> (label, unit, format)
_HOVER_EXTRA = {
    "x0_mm": ("x0", "mm", ".4g"),
    "x_max_mm": ("x_max", "mm", ".4g"),
    "force_margin_N": ("force margin", "N", ".3g"),
    "rank": ("rank", "", "d"),
}


def _hover(columns) -> tuple[list, str]:
    """customdata columns and the hover template of a design."""
    cols = ["A_r0_mm2", "d_mm"] + [c for c in _HOVER_EXTRA if c in columns]
    lines = [
        "stroke margin = %{x:.3g} µm",
        "(q_v,r)max = %{y:.4g} L/min",
        "A_r0 = %{customdata[0]:.4g} mm²",
        "d = %{customdata[1]:.4g} mm",
    ]
    for i, c in enumerate(cols[2:], start=2):
        lbl, u, fmt = _HOVER_EXTRA[c]
        lines.append(f"{lbl} = %{{customdata[{i}]:{fmt}}}" + (f" {u}" if u else ""))
    return cols, "<br>".join(lines)


def front_order(qvr_max, stroke_margin) -> tuple[np.ndarray, np.ndarray]:
    """Split points into a front, in drawing order, and the dominated rest.

    Parameters
    ----------
    qvr_max, stroke_margin : array-like, same length (any units): pilot flow (lower is better)
        and stroke margin (higher is better) of one bender's designs.

    Returns
    -------
    (front, dominated): integer index arrays. ``front`` holds the non-dominated points sorted by
    increasing qvr_max (ties by decreasing margin), so along it both coordinates increase
    strictly; ``dominated`` the others.
    """
    q = np.asarray(qvr_max, dtype=float)
    m = np.asarray(stroke_margin, dtype=float)
    order = np.lexsort((-m, q))  # by qvr_max, then the larger margin first
    best = -np.inf
    front = []
    for i in order:
        if m[i] > best:  # more margin than every point of less (or equal) flow
            front.append(i)
            best = m[i]
    front = np.asarray(front, dtype=int)
    dominated = np.setdiff1d(np.arange(q.size), front)
    return front, dominated


def pareto_figure(result=None, *, pareto=None, background: int = 2000) -> go.Figure:
    """(q_v,r)max against stroke margin, one trace per bender, hover with the design.

    Parameters
    ----------
    result : explorer.api.StudyResult, optional
        Its ranked rows with ``pareto_rank == 1`` are the front (unless ``pareto`` is given); up
        to ``background`` of its other ranked rows are drawn faintly behind it.
    pareto : pandas.DataFrame, optional
        An optimiser's front, with the columns of :data:`PARETO_COLUMNS`.
    background : int
        Largest number of dominated designs drawn (evenly spaced in rank order); 0 for none.

    Raises
    ------
    ValueError
        Neither ``result`` nor ``pareto`` given, or ``pareto`` lacks a required column.
    """
    if pareto is None and result is None:
        raise ValueError("pareto_figure needs a study result or a Pareto table (pareto=DataFrame)")
    if pareto is not None:
        missing = [c for c in PARETO_COLUMNS if c not in pareto.columns]
        if missing:
            raise ValueError(
                f"the Pareto table lacks column(s) {', '.join(missing)}; it needs {', '.join(PARETO_COLUMNS)}"
            )
        front, source = pareto, "optimiser's Pareto front"
        if "feasible" in front.columns:  # an optimiser's grid may hold infeasible rows
            front = front[front["feasible"].astype(bool)]
    else:
        front, source = result.ranked[result.ranked["pareto_rank"] == 1], "Pareto front of the sweep"
    if result is not None:
        order = list(result.study.catalog.names)
    else:
        order = []
    order += sorted(set(map(str, front["bender"])) - set(order))
    colors = bender_colors(order)

    fig = go.Figure()
    if result is not None and background > 0 and len(result.ranked):
        rest = result.ranked[result.ranked["pareto_rank"] > 1]
        if len(rest) > background:
            rest = rest.iloc[np.unique(np.linspace(0, len(rest) - 1, background).round().astype(int))]
        if len(rest):
            cols, tmpl = _hover(rest.columns)
            fig.add_trace(
                go.Scatter(
                    x=rest["stroke_margin_um"],
                    y=rest["qvr_max_lpm"],
                    mode="markers",
                    name=f"dominated designs ({len(rest)} shown)",
                    marker={"size": 5, "color": "rgba(150,150,150,0.35)"},
                    customdata=rest[cols].to_numpy(dtype=float),
                    text=rest["bender"],
                    hovertemplate=tmpl + "<extra>%{text}</extra>",
                )
            )
    front = front[
        np.isfinite(front["qvr_max_lpm"].to_numpy(dtype=float))
        & np.isfinite(front["stroke_margin_um"].to_numpy(dtype=float))
    ]
    cols, tmpl = _hover(front.columns)
    on_front = "on_front" in front.columns
    for name in order:
        part = front[front["bender"].astype(str) == name]
        if not len(part):
            continue
        on, off = front_order(part["qvr_max_lpm"], part["stroke_margin_um"])
        line = part.iloc[on]
        fig.add_trace(
            go.Scatter(
                x=line["stroke_margin_um"],
                y=line["qvr_max_lpm"],
                mode="lines+markers",
                name=name,
                legendgroup=name,
                meta={"role": "front", "bender": name},
                # an optimiser's rows off the global front (on_front False) are drawn smaller
                marker={
                    "size": np.where(line["on_front"].astype(bool), 10, 5) if on_front else 8,
                    "color": colors[name],
                    "line": {"width": 1, "color": "#ffffff"},
                },
                line={"color": colors[name], "width": 1.5},
                customdata=line[cols].to_numpy(dtype=float),
                hovertemplate=tmpl + f"<extra>{name}</extra>",
            )
        )
        if len(off):
            rest_b = part.iloc[off]
            fig.add_trace(
                go.Scatter(
                    x=rest_b["stroke_margin_um"],
                    y=rest_b["qvr_max_lpm"],
                    mode="markers",
                    name=f"{name}: dominated",
                    legendgroup=name,
                    showlegend=False,
                    meta={"role": "dominated", "bender": name},
                    marker={"size": 6, "symbol": "circle-open", "color": colors[name], "opacity": 0.7},
                    customdata=rest_b[cols].to_numpy(dtype=float),
                    hovertemplate=tmpl + f"<extra>{name} (dominated)</extra>",
                )
            )
    title = f"Pareto plot: (q_v,r)max (lower is better) vs stroke margin (higher is better); {source}"
    fig.update_layout(**base_layout(title, "stroke_margin", "qvr_max"))
    if not len(front):
        fig.add_annotation(
            text="no feasible design: no Pareto front",
            showarrow=False,
            xref="paper",
            yref="paper",
            x=0.5,
            y=0.5,
            font={"size": 16},
        )
    return fig
