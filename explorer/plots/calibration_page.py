"""The calibration report: what was fitted, how well the data determine it, the fitted responses
over the measured ones, the hold-out prediction and the consequences (self-contained HTML)."""

from __future__ import annotations

import html
import math

import numpy as np
import plotly.graph_objects as go

from explorer.core.io import write_text_atomic
from explorer.plots._style import base_layout
from explorer.plots.report_page import render_page

__all__ = ["calibration_figures", "calibration_page", "write_calibration_html"]

_DISPLAY_POINTS = 2000


def _table(frame, columns=None) -> str:
    if columns is not None:
        frame = frame[[c for c in columns if c in frame.columns]]
    t = frame.to_html(
        index=False, classes="data", border=0, na_rep="–", escape=True, float_format=lambda v: f"{v:.4g}"
    )
    return f'<div class="scroll">{t}</div>'


def _residual_figure(res) -> go.Figure:
    r = res.residuals
    labels = [
        f"{t}: {q}" + (" (hold-out)" if h else "") for t, q, h in zip(r["test"], r["quantity"], r["holdout"])
    ]
    fig = go.Figure()
    fig.add_bar(x=labels, y=r["residual_nominal"], name="nominal parameters", marker_color="#999999")
    fig.add_bar(x=labels, y=r["residual_fit"], name="fitted parameters", marker_color="#1f77b4")
    fig.add_hrect(y0=-1, y1=1, fillcolor="#2ca02c", opacity=0.12, line_width=0)
    fig.update_layout(
        **base_layout(
            "Residuals in standard uncertainties (history rows: rms over the samples); the band is +-1"
        ),
        barmode="group",
        yaxis_title="(model - measured)/uncertainty",
    )
    return fig


def _history_figures(res) -> list:
    out = []
    for test, (hists, nominal, fitted) in res.fit_histories.items():
        for hd, yn, yf in zip(hists, nominal, fitted):
            step = max(1, int(math.ceil(hd.t.size / _DISPLAY_POINTS)))
            t = hd.t[::step] * 1e3
            fig = go.Figure()
            fig.add_scatter(x=t, y=hd.values[::step], name="measured", mode="lines", line=dict(color="black"))
            fig.add_scatter(
                x=t,
                y=np.asarray(yn)[::step],
                name="nominal",
                mode="lines",
                line=dict(color="#999999", dash="dot"),
            )
            fig.add_scatter(
                x=t, y=np.asarray(yf)[::step], name="fitted", mode="lines", line=dict(color="#1f77b4")
            )
            held = " (hold-out: not fitted)" if test in res.holdout else ""
            fig.update_layout(
                **base_layout(f"{test}: {hd.signal}{held}"), xaxis_title="t [ms]", yaxis_title=hd.signal
            )
            out.append((f"{test}: {hd.signal}", fig))
    return out


def _profile_figures(res) -> list:
    out = []
    rows = res.parameters.set_index("parameter")
    s2 = max(1.0, res.chi2_fit / max(res.n_fit_points - len(rows), 1))
    for name, prof in res.profiles.items():
        unit = rows.loc[name, "unit"]
        fig = go.Figure()
        fig.add_scatter(x=prof[name], y=prof["chi2"], mode="lines+markers", name="profile chi^2")
        fig.add_hline(
            y=res.chi2_fit + 3.841458820694124 * s2, line_dash="dash", annotation_text="95 % threshold"
        )
        fig.update_layout(
            **base_layout(f"Profile of {name}: {rows.loc[name, 'statement']}"),
            xaxis_title=f"{name} [{unit}]" if unit else name,
            yaxis_title="chi^2",
        )
        out.append((f"profile: {name}", fig))
    return out


def _correlation_figure(res) -> go.Figure:
    c = res.correlation
    fig = go.Figure(
        go.Heatmap(
            z=c.to_numpy(),
            x=list(c.columns),
            y=list(c.index),
            zmin=-1,
            zmax=1,
            colorscale="RdBu",
            texttemplate="%{z:.2f}",
        )
    )
    fig.update_layout(**base_layout("Correlation of the estimates (linearised at the optimum)"))
    return fig


def calibration_figures(res) -> dict:
    """Every figure of the report, title -> plotly Figure."""
    figs = {"residuals": _residual_figure(res), "correlation": _correlation_figure(res)}
    figs.update(dict(_history_figures(res)))
    figs.update(dict(_profile_figures(res)))
    return figs


def calibration_page(res, *, title: str = "Calibration") -> str:
    """The whole report as one self-contained HTML page."""
    lines = res.summary_lines()
    summary = "<ul>" + "".join(f"<li>{html.escape(s)}</li>" for s in lines) + "</ul>"
    blocks = [
        ("Summary", summary),
        (
            "Parameters",
            _table(
                res.parameters,
                [
                    "parameter",
                    "unit",
                    "nominal",
                    "estimate",
                    "low_95",
                    "high_95",
                    "interval",
                    "determined",
                    "range_low",
                    "range_high",
                    "statement",
                ],
            ),
        ),
    ]
    if res.holdout:
        h = res.residuals[res.residuals["holdout"]]
        hs = res.holdout_summary
        blocks.append(
            (
                "Hold-out prediction",
                f"<p>Tests left out of the fit: {html.escape(', '.join(res.holdout))}. rms normalised residual "
                f"{hs['rms_nominal']:.3g} with the nominal parameters, {hs['rms_calibrated']:.3g} with the "
                f"calibrated study's values (1 = within the measurement's uncertainty)"
                + (
                    f"; model_low to model_high: its range across the undetermined parameters "
                    f"({html.escape(', '.join(res.undetermined))}), which the calibrated study keeps at "
                    f"the study's values"
                    if res.undetermined
                    else ""
                )
                + ".</p>"
                + _table(
                    h,
                    [
                        "test",
                        "kind",
                        "quantity",
                        "measured",
                        "uncertainty",
                        "model_nominal",
                        "model_calibrated",
                        "model_low",
                        "model_high",
                        "residual_nominal",
                        "residual_calibrated",
                    ],
                ),
            )
        )
    warn = (
        ("<ul>" + "".join(f"<li>{html.escape(w)}</li>" for w in res.warnings) + "</ul>")
        if res.warnings
        else "<p>None: with the calibrated study's values every consequence checked holds.</p>"
    )
    blocks.append(("Consequences", warn + _table(res.consequences)))
    figs = calibration_figures(res)
    blocks.append(("Residuals", figs.pop("residuals")))
    blocks.append(
        (
            "Residual table",
            _table(
                res.residuals,
                [
                    "test",
                    "kind",
                    "quantity",
                    "measured",
                    "uncertainty",
                    "model_nominal",
                    "model_fit",
                    "residual_nominal",
                    "residual_fit",
                    "holdout",
                    "where",
                ],
            ),
        )
    )
    for k, f in figs.items():
        blocks.append((k, f))
    blocks.append(("Starts", _table(res.starts)))
    return render_page(
        title, blocks, subtitle=f"{res.n_simulations} full-model simulations, {res.wall_s:.1f} s"
    )


def write_calibration_html(res, path, *, title: str = "Calibration") -> None:
    """Write :func:`calibration_page` atomically to ``path``."""
    write_text_atomic(path, calibration_page(res, title=title))
