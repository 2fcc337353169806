"""Every full-model test of the confirmed designs, and every metric against its requirement.

For each confirmed design: one figure with a row per test (the step sequence with all its
repeats, then each sine) drawing the demand (set point), the spool position, the ±2 % band of
each hold, the window at the end of each hold where the steady-state error and ripple are
measured, and the null window where the leakage is measured; beside it a table of every metric
of every test with its requirement and verdict (met / failed / not reached).

Input is plain data (no solver, no pipeline): per test a dict with its ``label``, ``kind``
(``"step"`` or ``"sine"``), the time history ``frame`` (a pandas table with ``t_ms``,
``X_ref_mm``, ``X_mm``), and the windows in ms; per design the verdicts (dicts with ``metric``,
``test``, ``value``, ``bound``, ``verdict``, ``detail``, ``origin``, ``reason``) and the metrics
of each test. Time histories are decimated for display (about ``points`` samples a trace,
keeping each bucket's extremes, so a limit cycle stays visible; float32 in the page, 0.1 nm
and 10 ns resolution at these scales).
"""

from __future__ import annotations

import base64
import html
import math
from functools import lru_cache

import numpy as np
import plotly.graph_objects as go
import plotly.io as pio

from explorer.plots._style import FIGURE_CONFIG

__all__ = [
    "decimate_indices",
    "confirmation_figure",
    "confirmation_figure_dict",
    "metrics_table_html",
    "design_block_html",
    "confirmation_section_html",
    "DISPLAY_POINTS",
    "STEP_DISPLAY_METRICS",
    "SINE_DISPLAY_METRICS",
    "VERDICT_COLORS",
]

#: samples a trace keeps for display (the full histories stay in histories/)
DISPLAY_POINTS = 2000

#: metrics shown for each kind of test (those present), beside any metric with a requirement
STEP_DISPLAY_METRICS = (
    "rise_time_ms",
    "rise_time_ms_first",
    "rise_time_ms_worst",
    "overshoot_pct",
    "overshoot_pct_worst",
    "settling_time_ms",
    "settling_time_ms_worst",
    "steady_state_error_um",
    "steady_state_error_um_worst",
    "hold_ripple_um",
    "hold_ripple_um_worst",
    "hunting",
    "hunting_amplitude_um",
    "hunting_frequency_Hz",
    "q_null_lpm",
    "q_null_lpm_first",
    "q_null_lpm_worst",
    "x_null_l_um",
    "x_null_r_um",
    "fall_time_ms",
)
SINE_DISPLAY_METRICS = (
    "phase_lag_deg",
    "phase_lag_shift_deg",
    "amplitude_ratio_db",
    "X_amplitude_mm",
    "X_reached_mm",
    "X_mean_um",
    "q_null_lpm",
)
#: phase_lag_shift_deg (the lag read off a trace) is shown beside the first harmonic's only where
#: the two differ by more than this [deg] at some sine test
PHASE_TWO_WAYS_DEG = 2.0

#: cell colours of the verdicts
VERDICT_COLORS = {"met": "#d9f2d9", "failed": "#f9d0d0", "not reached": "#fde3c0"}

_SET = "#7f7f7f"
_X = "#2ca02c"
_BAND = "rgba(44, 160, 44, 0.13)"
_HOLD = "rgba(255, 127, 14, 0.16)"
_NULL = "rgba(31, 119, 180, 0.12)"
_SINE = "rgba(148, 103, 189, 0.10)"


def decimate_indices(y: np.ndarray, points: int = DISPLAY_POINTS) -> np.ndarray:
    """Indices of about ``points`` samples of ``y`` for display: the first and last, and the
    smallest and largest sample of each of ``points // 2`` equal buckets, in time order (peaks
    and limit cycles survive, unlike every n-th sample)."""
    y = np.asarray(y, dtype=float)
    n = y.size
    if n <= points:
        return np.arange(n)
    buckets = max(points // 2, 1)
    k = -(-n // buckets)
    pad = np.full(buckets * k, np.nan)
    pad[:n] = y
    blocks = pad.reshape(buckets, k)
    finite = np.isfinite(blocks)
    lo = np.argmin(np.where(finite, blocks, np.inf), axis=1)
    hi = np.argmax(np.where(finite, blocks, -np.inf), axis=1)
    base = np.arange(buckets) * k
    keep = np.r_[0, n - 1, base + lo, base + hi]
    return np.unique(keep[keep < n])


def _change_points(y: np.ndarray) -> np.ndarray:
    """Indices where a piecewise-constant ``y`` changes (each side), with the ends."""
    y = np.asarray(y, dtype=float)
    if y.size < 3:
        return np.arange(y.size)
    ch = np.nonzero(np.diff(y) != 0)[0]
    return np.unique(np.r_[0, ch, ch + 1, y.size - 1])


def _col(frame, name):
    return np.asarray(frame[name], dtype=float)


def _typed(a: np.ndarray) -> dict:
    """A float32 typed-array spec of plotly.js (base64): a third of the JSON of a number list."""
    return {"dtype": "f4", "bdata": base64.b64encode(np.ascontiguousarray(a, dtype="<f4").tobytes()).decode()}


@lru_cache(maxsize=1)
def _template() -> dict:
    return pio.templates["plotly_white"].to_plotly_json()


def confirmation_figure_dict(
    tests: list[dict], title: str, *, points: int = DISPLAY_POINTS, band_pct: float = 2.0
) -> dict:
    """The figure of :func:`confirmation_figure` as a plain plotly.js dict (data, layout), built
    without plotly's per-property validation (a tenth of the time; the report uses it)."""
    n = max(len(tests), 1)
    gap = min(0.08, 0.35 / n)
    h = (1.0 - gap * (n - 1)) / n
    data, shapes, notes = [], [], []
    layout: dict = {}
    for row in range(1, n + 1):
        ax = "" if row == 1 else str(row)
        top = 1.0 - (row - 1) * (h + gap)
        layout[f"xaxis{ax}"] = {
            "anchor": f"y{ax}",
            "domain": [0.0, 1.0],
            "title": {"text": "t [ms]" if row == n else ""},
        }
        layout[f"yaxis{ax}"] = {"anchor": f"x{ax}", "domain": [top - h, top], "title": {"text": "X [mm]"}}
        if row <= len(tests):
            t = tests[row - 1]
            reps = len(t.get("holds_ms", ()))
            text = f"{t['label']} {t['kind']}" + (f" × {reps}" if t["kind"] == "step" and reps > 1 else "")
            notes.append(
                {
                    "text": text,
                    "x": 0.5,
                    "y": top,
                    "xref": "paper",
                    "yref": "paper",
                    "showarrow": False,
                    "xanchor": "center",
                    "yanchor": "bottom",
                    "font": {"size": 14},
                }
            )

    def rect(ax, x0, x1, color, y0=None, y1=None):
        band = y0 is not None
        shapes.append(
            {
                "type": "rect",
                "xref": f"x{ax}",
                "yref": f"y{ax}" if band else f"y{ax} domain",
                "x0": x0,
                "x1": x1,
                "y0": y0 if band else 0,
                "y1": y1 if band else 1,
                "fillcolor": color,
                "line": {"width": 0},
                "layer": "below",
            }
        )

    for row, t in enumerate(tests, start=1):
        ax = "" if row == 1 else str(row)
        frame = t["frame"]
        time_ms, X, ref = _col(frame, "t_ms"), _col(frame, "X_mm"), _col(frame, "X_ref_mm")
        if t["kind"] == "step":
            s = float(t["step_mm"])
            half = abs(s) * band_pct / 100.0
            for a, b in t.get("holds_ms", ()):
                rect(ax, a, b, _BAND, s - half, s + half)
            for a, b in t.get("windows_ms", ()):
                rect(ax, a, b, _HOLD)
            for a, b in t.get("null_ms", ()):
                rect(ax, a, b, _NULL)
            ir = _change_points(ref)
        else:
            a, b = t.get("analysed_ms", (math.nan, math.nan))
            if math.isfinite(a) and math.isfinite(b):
                rect(ax, a, b, _SINE)
            ir = decimate_indices(ref, points)
        ix = decimate_indices(X, points)
        for idx, name, group, line, sym in (
            (ir, "set point X_ref", "ref", {"color": _SET, "dash": "dash", "width": 1.3}, "X_ref"),
            (ix, "spool X", "X", {"color": _X, "width": 1.5}, "X"),
        ):
            data.append(
                {
                    "type": "scatter",
                    "mode": "lines",
                    "x": _typed(time_ms[idx]),
                    "y": _typed(ref[idx] if group == "ref" else X[idx]),
                    "xaxis": f"x{ax}",
                    "yaxis": f"y{ax}",
                    "name": name,
                    "legendgroup": group,
                    "showlegend": row == 1,
                    "line": line,
                    "hovertemplate": f"t = %{{x:.3f}} ms<br>{sym} = %{{y:.4f}} mm<extra></extra>",
                }
            )
    # legend entries for the shaded windows (shapes have none)
    for name, color in (
        (f"±{band_pct:g} % band of the hold", _BAND),
        ("hold window (error, ripple)", _HOLD),
        ("null window (leakage)", _NULL),
        ("analysed sine cycles", _SINE),
    ):
        data.append(
            {
                "type": "scatter",
                "mode": "markers",
                "x": [None],
                "y": [None],
                "name": name,
                "hoverinfo": "skip",
                "marker": {"symbol": "square", "size": 12, "color": color},
            }
        )
    layout.update(
        template=_template(),
        title={"text": title, "x": 0.01, "xanchor": "left"},
        height=240 + 210 * n,
        hovermode="closest",
        margin={"l": 70, "r": 30, "t": 150, "b": 50},
        # above the first panel's title (at the top of its plot area), below the figure's title
        legend={"orientation": "h", "y": 1.0 + 34.0 / (40 + 210 * n), "yanchor": "bottom", "x": 0.0},
        shapes=shapes,
        annotations=notes,
    )
    return {"data": data, "layout": layout}


def confirmation_figure(
    tests: list[dict], title: str, *, points: int = DISPLAY_POINTS, band_pct: float = 2.0
) -> go.Figure:
    """One row per test: demand (set point, dashed), spool position X, and for a step the
    ±``band_pct`` % band of each hold (green), the hold window (orange) and the null window
    (blue); for a sine the analysed cycles (violet).

    ``tests``: dicts with ``label``, ``kind``, ``frame`` (a table or a dict of arrays with
    ``t_ms``, ``X_ref_mm``, ``X_mm``) and, for a step, ``step_mm``, ``holds_ms`` [(t_rise,
    t_fall)], ``windows_ms`` [(t0, t1)] (the steady-state windows) and ``null_ms`` [(t0, t1)];
    for a sine ``analysed_ms`` (t0, t1).
    """
    return go.Figure(confirmation_figure_dict(tests, title, points=points, band_pct=band_pct))


def _fmt(value) -> str:
    if value is None:
        return "–"
    if isinstance(value, (bool, np.bool_)):
        return "yes" if value else "no"
    if isinstance(value, (int, float, np.floating, np.integer)):
        v = float(value)
        return "–" if math.isnan(v) else f"{v:.4g}"  # no value: the cell's verdict says why
    return html.escape(str(value))


def metrics_table_html(metrics: dict, verdicts: list[dict], labels: list[str], kinds: list[str]) -> str:
    """Every metric of every test against its requirement.

    ``metrics``: test label -> {metric: value}; ``verdicts``: one dict per requirement and test
    (``metric``, ``test``, ``value``, ``bound``, ``verdict``, ``detail``, ``origin``, ``reason``).
    Rows are metrics, columns tests; a cell with a requirement is coloured by its verdict and
    says it (met / failed / not reached), its bound in the tooltip; the last column lists the
    bounds with their origin (default or study).
    """
    by_cell = {(v["metric"], v["test"]): v for v in verdicts}
    names: list[str] = []
    for kind, pool in (("step", STEP_DISPLAY_METRICS), ("sine", SINE_DISPLAY_METRICS)):
        if kind in kinds:
            for m in pool:
                if m not in names and any(
                    m in metrics.get(lab, {}) for lab, k in zip(labels, kinds) if k == kind
                ):
                    names.append(m)
    if "phase_lag_shift_deg" in names and not any(
        abs(
            float(metrics.get(lab, {}).get("phase_lag_shift_deg", 0.0))
            - float(metrics.get(lab, {}).get("phase_lag_deg", 0.0))
        )
        > PHASE_TWO_WAYS_DEG
        for lab in labels
    ):
        names.remove("phase_lag_shift_deg")
    for v in verdicts:
        if v["metric"] not in names:
            names.append(v["metric"])
    head = "".join(f"<th>{html.escape(lab)}</th>" for lab in labels)
    rows = []
    for m in names:
        cells = []
        bounds: dict = {}
        for lab in labels:
            value = metrics.get(lab, {}).get(m)
            v = by_cell.get((m, lab))
            if v is None:
                cells.append(f"<td>{_fmt(value)}</td>")
                continue
            bounds.setdefault((v["bound"], v["origin"]), []).append(lab)
            color = VERDICT_COLORS.get(v["verdict"], "#ffffff")
            tip = html.escape(f"{m} {v['bound']} ({v['origin']}): {v['verdict']}, {v['detail']}", quote=True)
            word = v["verdict"] if v["verdict"] != "not reached" else f"not reached: {v['detail']}"
            cells.append(
                f'<td style="background:{color}" title="{tip}">{_fmt(value)}'
                f"<br><small>{html.escape(word)}</small></td>"
            )
        req = (
            "; ".join(
                f"{html.escape(b)} ({o}{'' if len(labs) == len(labels) else ', ' + ', '.join(labs)})"
                for (b, o), labs in bounds.items()
            )
            or "–"
        )
        rows.append(f"<tr><td>{html.escape(m)}</td>{''.join(cells)}<td>{req}</td></tr>")
    return (
        f'<div class="scroll"><table class="data"><tr><th>metric</th>{head}<th>requirement</th></tr>'
        + "".join(rows)
        + "</table></div>"
    )


def design_block_html(design: dict, *, div_id: str, points: int = DISPLAY_POINTS) -> str:
    """One confirmed design: a heading line (status, failures), its tests' figure and its table.

    ``design``: ``title``, ``status``, ``failed`` (text), ``tests`` (as for
    :func:`confirmation_figure`), ``metrics``, ``verdicts``, ``labels``, ``kinds``.
    """
    status = design.get("status", "")
    color = {"pass": "#1a7f1a", "fail": "#b00020", "error": "#b00020", "unchecked": "#a06000"}.get(
        status, "#555"
    )
    parts = [
        f'<h3>{html.escape(design["title"])} — <span style="color:{color}">{html.escape(status)}</span></h3>'
    ]
    if design.get("failed"):
        parts.append(f'<p class="note">failed: {html.escape(design["failed"])}</p>')
    if design.get("tests"):
        fig = confirmation_figure_dict(design["tests"], design["title"], points=points)
        parts.append(
            '<div class="figure">'
            + pio.to_html(
                fig,
                include_plotlyjs=False,
                full_html=False,
                div_id=div_id,
                config=dict(FIGURE_CONFIG),
                default_width="100%",
                validate=False,
            )
            + "</div>"
        )
    else:
        parts.append('<p class="note">no time history stored (the simulations failed)</p>')
    parts.append(
        metrics_table_html(
            design.get("metrics", {}),
            design.get("verdicts", []),
            design.get("labels", []),
            design.get("kinds", []),
        )
    )
    return "\n".join(parts)


def confirmation_section_html(
    designs: list[dict], requirements: list[dict] | None = None, *, points: int = DISPLAY_POINTS
) -> str:
    """The report's section: the requirements in force (``requirements``: dicts with ``metric``,
    ``bound``, ``tests``, ``origin``, ``reason``), then one block per design."""
    parts = []
    if requirements is not None:
        if requirements:
            rows = "".join(
                f"<tr><td>{html.escape(r['metric'])}</td><td>{html.escape(r['bound'])}</td>"
                f"<td>{html.escape(', '.join(r['tests']))}</td><td>{html.escape(r['origin'])}</td>"
                f"<td>{html.escape(r.get('reason', ''))}</td></tr>"
                for r in requirements
            )
            parts.append(
                "<p>Requirements in force (a metric with no value, –: set point never reached, never settled, "
                "fails its requirement; <b>pass</b> means every one was evaluated and met):</p>"
                '<div class="scroll"><table class="data"><tr><th>metric</th><th>bound</th><th>tests</th>'
                f"<th>origin</th><th>reason</th></tr>{rows}</table></div>"
            )
        else:
            parts.append("<p>No requirement is in force: every confirmed design is <b>unchecked</b>.</p>")
    for i, d in enumerate(designs):
        parts.append(design_block_html(d, div_id=f"confirm-{i}", points=points))
    return "\n".join(parts)
