"""Shared look of the explorer's figures: one colour per catalog bender, axis labels from the
nomenclature, hover number formats. Imported only by the modules of :mod:`explorer.plots`."""

from __future__ import annotations

import base64

import numpy as np

from explorer.core.units import DISPLAY_LABEL, NOMENCLATURE

__all__ = ["BENDER_PALETTE", "bender_colors", "label", "unit", "hover_line", "base_layout", "typed_array"]

#: qualitative palette (plotly's D3), one colour per bender in catalog order
BENDER_PALETTE = (
    "#1f77b4",
    "#ff7f0e",
    "#2ca02c",
    "#d62728",
    "#9467bd",
    "#8c564b",
    "#e377c2",
    "#7f7f7f",
    "#bcbd22",
    "#17becf",
)

#: plotly's default figure config for every figure the explorer writes
FIGURE_CONFIG = {"displaylogo": False, "responsive": True}


def bender_colors(names) -> dict:
    """name -> colour, by position in ``names`` (pass the catalog's order for stable colours)."""
    return {n: BENDER_PALETTE[i % len(BENDER_PALETTE)] for i, n in enumerate(names)}


def label(name: str) -> str:
    """Axis label of quantity ``name``: meaning and display unit (``"... x_max [mm]"``)."""
    return NOMENCLATURE[name].label


def unit(name: str) -> str:
    """Display unit text of quantity ``name`` (``"mm²"``)."""
    return DISPLAY_LABEL[NOMENCLATURE[name].display]


def hover_line(symbol: str, ref: str, name: str, fmt: str = ".4g") -> str:
    """One hover-template line ``symbol = %{ref:fmt} unit``."""
    u = unit(name)
    return f"{symbol} = %{{{ref}:{fmt}}}" + (f" {u}" if u else "")


def base_layout(title: str, x_name: str | None = None, y_name: str | None = None, **kw) -> dict:
    """Common layout: white template, title, axis labels from the nomenclature, unified legend."""
    layout = dict(
        template="plotly_white",
        title={"text": title, "x": 0.01, "xanchor": "left"},
        hovermode="closest",
        legend={"orientation": "v"},
        margin={"l": 70, "r": 30, "t": 70, "b": 60},
        height=480,
    )
    if x_name:
        layout["xaxis"] = {"title": {"text": label(x_name)}}
    if y_name:
        layout["yaxis"] = {"title": {"text": label(y_name)}}
    layout.update(kw)
    return layout


def typed_array(a, dtype: str = "f4") -> dict:
    """A numeric array as a plotly.js typed-array spec (``{"dtype", "bdata", "shape"}``, base64 of
    the raw little-endian values): what plotly writes for a numpy array in a trace, for places
    it does not convert itself (the arguments of an updatemenu button). NaN stays NaN."""
    arr = np.ascontiguousarray(np.asarray(a, dtype=np.dtype(dtype).newbyteorder("<")))
    spec = {"dtype": dtype, "bdata": base64.b64encode(arr.tobytes()).decode("ascii")}
    if arr.ndim > 1:
        spec["shape"] = ", ".join(str(n) for n in arr.shape)
    return spec
