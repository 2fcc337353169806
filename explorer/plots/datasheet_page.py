"""The datasheet page: one self-contained HTML file (plotly.js embedded once, works offline) with
the Bode plot (amplitude ratio and phase lag per amplitude, the -3 dB and -90 deg marks and the
fitted second-order model), the step family, the flow curve with its hysteresis loop, the
internal-leakage curve, the supply-pressure sensitivity and a table of the headline figures
with units, beside a reference valve's figures where given.

Input: a :class:`explorer.datasheet.Datasheet`.
"""

from __future__ import annotations

import html
import math
from pathlib import Path

import plotly.graph_objects as go
import plotly.io as pio
from plotly.offline import get_plotlyjs
from plotly.subplots import make_subplots

from explorer.core.io import dumps, write_csv_atomic, write_text_atomic
from explorer.plots._style import BENDER_PALETTE, FIGURE_CONFIG

__all__ = [
    "bode_figure",
    "step_figure",
    "flow_curve_figure",
    "leakage_figure",
    "datasheet_figures",
    "render_datasheet_html",
    "write_datasheet_html",
    "write_datasheet",
]


def _layout(title, **kw):
    out = dict(
        template="plotly_white",
        title={"text": title, "x": 0.01, "xanchor": "left"},
        height=460,
        margin={"l": 70, "r": 30, "t": 60, "b": 55},
        hovermode="closest",
    )
    out.update(kw)
    return out


def bode_figure(ds) -> go.Figure:
    """Amplitude ratio [dB] and phase lag [deg] against frequency [Hz, log], one colour per
    amplitude; markers at the -3 dB and -90 deg frequencies; the fitted second order dashed."""
    fig = make_subplots(
        rows=2,
        cols=1,
        shared_xaxes=True,
        vertical_spacing=0.06,
        subplot_titles=("Amplitude ratio", "Phase lag"),
    )
    fr = ds.frequency_response
    fr = fr[fr["supply_factor"] == 1.0]
    for i, row in enumerate(ds.amplitudes.itertuples(index=False)):
        color = BENDER_PALETTE[i % len(BENDER_PALETTE)]
        part = fr[fr["amplitude_pct"] == row.amplitude_pct].sort_values("frequency_Hz")
        where = f"about {row.bias_mm:g} mm" if row.bias_mm else "about null"
        name = f"±{row.amplitude_pct:g} % ({row.amplitude_mm:g} mm {where})"
        fig.add_trace(
            go.Scatter(
                x=part["frequency_Hz"],
                y=part["amplitude_ratio_db"],
                name=name,
                mode="lines+markers",
                line={"color": color},
                marker={"size": 5},
                legendgroup=name,
                hovertemplate="f = %{x:.4g} Hz<br>%{y:.3f} dB<extra>" + name + "</extra>",
            ),
            row=1,
            col=1,
        )
        fig.add_trace(
            go.Scatter(
                x=part["frequency_Hz"],
                y=part["phase_lag_deg"],
                name=name,
                mode="lines+markers",
                line={"color": color},
                marker={"size": 5},
                legendgroup=name,
                showlegend=False,
                hovertemplate="f = %{x:.4g} Hz<br>%{y:.2f} deg<extra>" + name + "</extra>",
            ),
            row=2,
            col=1,
        )
        if math.isfinite(row.f_minus3dB_Hz):
            fig.add_trace(
                go.Scatter(
                    x=[row.f_minus3dB_Hz],
                    y=[-3.0],
                    mode="markers",
                    legendgroup=name,
                    showlegend=False,
                    marker={
                        "symbol": "diamond",
                        "size": 11,
                        "color": color,
                        "line": {"color": "black", "width": 1},
                    },
                    hovertemplate=f"-3 dB at {row.f_minus3dB_Hz:.4g} Hz<extra>{name}</extra>",
                ),
                row=1,
                col=1,
            )
        if math.isfinite(row.f_minus90deg_Hz):
            fig.add_trace(
                go.Scatter(
                    x=[row.f_minus90deg_Hz],
                    y=[90.0],
                    mode="markers",
                    legendgroup=name,
                    showlegend=False,
                    marker={
                        "symbol": "diamond",
                        "size": 11,
                        "color": color,
                        "line": {"color": "black", "width": 1},
                    },
                    hovertemplate=f"-90° at {row.f_minus90deg_Hz:.4g} Hz<extra>{name}</extra>",
                ),
                row=2,
                col=1,
            )
    fit = ds.transfer_function.get("fit")
    if fit:
        tf = ds.transfer_function
        name = (
            f"2nd order fit: f_n = {tf['f_n_Hz']:.4g} Hz, ζ = {tf['zeta']:.3g}, "
            f"τ = {tf['dead_time_ms']:.3g} ms"
        )
        fig.add_trace(
            go.Scatter(
                x=fit["frequency_Hz"],
                y=fit["amplitude_ratio_db"],
                name=name,
                mode="lines",
                line={"color": "black", "dash": "dash", "width": 1.2},
                legendgroup="fit",
            ),
            row=1,
            col=1,
        )
        fig.add_trace(
            go.Scatter(
                x=fit["frequency_Hz"],
                y=fit["phase_lag_deg"],
                name=name,
                mode="lines",
                showlegend=False,
                line={"color": "black", "dash": "dash", "width": 1.2},
                legendgroup="fit",
            ),
            row=2,
            col=1,
        )
    fig.add_hline(y=-3.0, line={"color": "#888", "dash": "dot", "width": 1}, row=1, col=1)
    fig.add_hline(y=90.0, line={"color": "#888", "dash": "dot", "width": 1}, row=2, col=1)
    fig.update_xaxes(type="log", row=1, col=1)
    fig.update_xaxes(type="log", title_text="frequency f [Hz]", row=2, col=1)
    fig.update_yaxes(title_text="amplitude ratio [dB]", row=1, col=1)
    fig.update_yaxes(title_text="phase lag [deg]", row=2, col=1)
    fig.update_layout(**_layout("Frequency response (spool position / demand)", height=720))
    return fig


def step_figure(ds) -> go.Figure:
    """Spool position [mm] against time [ms] of each step (the last of its repeats, from its
    rising edge)."""
    fig = go.Figure()
    h = ds.step_histories
    for i, s in enumerate(sorted(h["step_pct"].unique()) if len(h) else []):
        part = h[h["step_pct"] == s]
        color = BENDER_PALETTE[i % len(BENDER_PALETTE)]
        fig.add_trace(
            go.Scatter(
                x=part["t_ms"],
                y=part["X_ref_mm"],
                mode="lines",
                showlegend=False,
                line={"color": color, "dash": "dot", "width": 1},
                hoverinfo="skip",
            )
        )
        fig.add_trace(
            go.Scatter(
                x=part["t_ms"],
                y=part["X_mm"],
                mode="lines",
                name=f"{s:g} % step",
                line={"color": color},
                hovertemplate="t = %{x:.3f} ms<br>X = %{y:.4f} mm<extra></extra>",
            )
        )
    fig.update_layout(
        **_layout(
            "Step responses (demand dotted)",
            xaxis={"title": {"text": "time t [ms]"}},
            yaxis={"title": {"text": "spool position X [mm]"}},
        )
    )
    return fig


def flow_curve_figure(ds) -> go.Figure:
    """Load flow [L/min] against command [% of rated], the whole triangular cycle: the two
    branches make the hysteresis loop."""
    fc = ds.flow_curve
    fig = go.Figure()
    fig.add_trace(
        go.Scatter(
            x=fc["command_pct"],
            y=fc["Q_lpm"],
            mode="lines",
            name="flow curve (whole cycle)",
            line={"color": BENDER_PALETTE[0]},
            hovertemplate="command = %{x:.2f} %<br>Q = %{y:.3f} L/min<extra></extra>",
        )
    )
    s = ds.summary
    note = (
        f"hysteresis {s['hysteresis_pct']:.3g} %, threshold {s['threshold_pct']:.3g} %, "
        f"linearity {s['linearity_error_pct']:.3g} %, symmetry {s['symmetry_error_pct']:.3g} %"
    )
    fig.update_layout(
        **_layout(
            f"Flow curve, no load ({note})",
            xaxis={"title": {"text": "command [% of rated]"}},
            yaxis={"title": {"text": "load flow Q [L/min]"}},
        )
    )
    return fig


def leakage_figure(ds) -> go.Figure:
    """Quiescent flow [L/min] against the held spool position [mm]: pilot, main stage, total."""
    lk = ds.leakage
    fig = go.Figure()
    for col, name, color in (
        ("total_lpm", "total", "black"),
        ("pilot_lpm", "pilot (both piezo-valves)", BENDER_PALETTE[0]),
        ("main_stage_lpm", "main-stage clearance", BENDER_PALETTE[1]),
    ):
        fig.add_trace(
            go.Scatter(
                x=lk["X_mm"],
                y=lk[col],
                mode="lines+markers",
                name=name,
                line={"color": color},
                hovertemplate="X = %{x:.4f} mm<br>%{y:.4f} L/min<extra>" + name + "</extra>",
            )
        )
    fig.update_layout(
        **_layout(
            "Internal leakage (ports A and B blocked)",
            xaxis={"title": {"text": "held spool position X [mm]"}},
            yaxis={"title": {"text": "quiescent flow [L/min]"}},
        )
    )
    return fig


def datasheet_figures(ds) -> dict:
    """name -> figure of the page."""
    return {
        "bode": bode_figure(ds),
        "steps": step_figure(ds),
        "flow": flow_curve_figure(ds),
        "leakage": leakage_figure(ds),
    }


def _fmt(v) -> str:
    if v is None:
        return "–"
    if isinstance(v, float):
        return "–" if not math.isfinite(v) else f"{v:.4g}"
    return html.escape(str(v))


def _table(frame) -> str:
    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in frame.columns)
    body = "".join(
        "<tr>" + "".join(f"<td>{_fmt(v)}</td>" for v in row) + "</tr>"
        for row in frame.itertuples(index=False)
    )
    return f'<table class="data"><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>'


_CSS = """body{font-family:system-ui,sans-serif;margin:24px;color:#222;max-width:1200px}
table.data{border-collapse:collapse;margin:8px 0 20px 0;font-size:14px}
table.data th,table.data td{border-bottom:1px solid #ddd;padding:4px 10px;text-align:left}
table.data td:not(:first-child){text-align:right}
.note{color:#555;font-size:13px;max-width:1000px}"""


def render_datasheet_html(ds) -> str:
    """The page as one string (plotly.js inlined once, every figure a div)."""
    figs = datasheet_figures(ds)
    divs = "\n".join(
        f"<h2>{html.escape(title)}</h2>"
        + pio.to_html(
            figs[key], include_plotlyjs=False, full_html=False, div_id=f"ds-{key}", config=FIGURE_CONFIG
        )
        for key, title in (
            ("bode", "Frequency response"),
            ("steps", "Step responses"),
            ("flow", "Flow curve"),
            ("leakage", "Internal leakage"),
        )
    )
    s = ds.summary
    ref = ds.reference or {}
    ref_note = (
        (
            f"<p class='note'>Reference valve: {html.escape(str(ref.get('name', '')))}. Source: "
            f"{html.escape(str(ref.get('source', '')))}.</p>"
        )
        if ref
        else ""
    )
    fail = ""
    if ds.failures:
        fail = "<p class='note'><b>Failed simulations:</b> " + html.escape("; ".join(ds.failures)) + "</p>"
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>Datasheet {html.escape(ds.name)}</title>
<style>{_CSS}</style><script type="text/javascript">{get_plotlyjs()}</script></head><body>
<h1>Datasheet: {html.escape(ds.name)}</h1>
<p class="note">Virtual test bench on the full model, in the manner of ISO 10770-1, at a supply
pressure of {s["supply_pressure_bar"]:.4g} bar and a stroke of ±{s["stroke_mm"]:.4g} mm (rated command);
{s["n_simulations"]} simulations, {s["simulated_s"]:.3g} s simulated. Amplitudes up to half the stroke are
run about mid-stroke (the piezo-valves are preloaded shut at null, a dead band the threshold measures);
the flow-curve hysteresis depends on the sweep rate (the PID's following lag) and is given at the sweep stated.</p>
{_controller_note(s)}
{_resonance_note(s)}
<h2>Headline figures</h2>{_table(ds.headline)}{ref_note}{fail}
{_phase_two_ways(s)}
<h2>Supply-pressure sensitivity</h2>{_table(ds.sensitivity)}
<p class="note">Null leakage (here and in the headline figures) {html.escape(str(s.get("q_null_measured", "")))};
the leakage curve holds each position after a ramp from rest.</p>
<h2>Step responses</h2>{_table(ds.steps)}
{divs}
</body></html>
"""


def _resonance_note(s: dict) -> str:
    """A flag above the headline figures for every resonance peak above +3 dB."""
    peaks = s.get("resonances") or []
    if not peaks:
        return ""
    return (
        "<p class='note' style='color:#b00020'><b>Resonance:</b> "
        + html.escape("; ".join(peaks))
        + ". The response amplifies the demand there: the -3 dB frequency alone does not describe it.</p>"
    )


def _phase_two_ways(s: dict) -> str:
    """The frequency points where the first-harmonic lag (ISO 10770-1) and the lag read off the
    trace (the shift of the mean-level crossings) differ by more than 2 deg: both, side by side."""
    rows = []
    for a in s.get("amplitudes", []):
        for p in a.get("phase_two_ways") or []:
            rows.append(
                f"<tr><td>±{a['amplitude_pct']:g} %</td><td>{p['frequency_Hz']:.4g}</td>"
                f"<td>{p['phase_lag_deg']:.1f}</td><td>{p['phase_lag_shift_deg']:.1f}</td></tr>"
            )
    if not rows:
        return ""
    return (
        "<h2>Phase lag two ways</h2><p class='note'>Where they differ by more than 2°: phase_lag_deg, the "
        "first harmonic (the frequency response of ISO 10770-1), and phase_lag_shift_deg, 360·f times the "
        "time shift between the demand's and the response's mean-level crossings (what a trace shows).</p>"
        '<table class="data"><thead><tr><th>amplitude</th><th>frequency_Hz</th><th>phase_lag_deg</th>'
        "<th>phase_lag_shift_deg</th></tr></thead><tbody>" + "".join(rows) + "</tbody></table>"
    )


def _controller_note(s: dict) -> str:
    """The controller the sheet was measured with, when the caller said (``summary["controller"]``)."""
    c = s.get("controller")
    if not isinstance(c, dict):
        st = s.get("controller_structure")
        return f"<p class='note'>Controller structure: {html.escape(str(st))}.</p>" if st else ""
    what = "tuned for this design" if c.get("source") == "tuned" else "the study's fixed [controller] gains"
    gains = (
        f"K_p {c.get('K_p_V_per_mm', float('nan')):.4g} V/mm, K_I {c.get('K_I_V_per_mm_s', float('nan')):.4g} "
        f"V/(mm s), K_D {c.get('K_D_V_s_per_mm', float('nan')):.4g} V s/mm, "
        f"N {c.get('filter_coefficient_per_s', float('nan')):.4g} 1/s, anti-windup {c.get('anti_windup', '')}"
    )
    if s.get("controller_structure"):
        gains += f", structure {s['controller_structure']}"
    note = f" {c['note']}" if c.get("note") else ""
    return f"<p class='note'>Controller ({html.escape(what)}): {html.escape(gains)}.{html.escape(note)}</p>"


def write_datasheet_html(ds, path) -> Path:
    """Write :func:`render_datasheet_html` to ``path`` (atomically) and return the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(path, render_datasheet_html(ds))
    return path


#: the CSV files of :func:`write_datasheet`: file name -> Datasheet attribute
CSV_FILES = {
    "frequency_response.csv": "frequency_response",
    "amplitudes.csv": "amplitudes",
    "steps.csv": "steps",
    "step_histories.csv": "step_histories",
    "flow_curve.csv": "flow_curve",
    "leakage.csv": "leakage",
    "supply_sensitivity.csv": "sensitivity",
    "headline.csv": "headline",
}


def write_datasheet(ds, out_dir) -> dict:
    """Write ``datasheet.html``, ``datasheet.json`` (the summary) and one CSV per curve into
    ``out_dir``; return name -> path. ``frequency_response.csv`` starts with the contract's
    columns amplitude_pct, frequency_Hz, amplitude_ratio_db, phase_lag_deg."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"datasheet.html": write_datasheet_html(ds, out / "datasheet.html")}
    p = out / "datasheet.json"
    write_text_atomic(p, dumps(ds.summary) + "\n")
    paths["datasheet.json"] = p
    for name, attr in CSV_FILES.items():
        p = out / name
        write_csv_atomic(p, getattr(ds, attr))
        paths[name] = p
    return paths
