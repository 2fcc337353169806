"""The Dash app of ``explorer serve``: the design panel (live simplified model, yield and
feasibility map), Simulate (the full model's tests of the design, pinned designs side by side),
Run (study runs as background jobs) and the endpoints for scripts beside it.
"""

from __future__ import annotations

import math

import dash
from dash import Input, Output, State, dcc, html
from flask import Response, abort, request, send_from_directory

from explorer.core.errors import ExplorerError
from explorer.core.io import dumps
from explorer.core.units import DISPLAY_FACTOR as F
from explorer.physics.constraints import CONSTRAINT_MEANING
from explorer.serve.service import EDITABLE, READ_ONLY_MESSAGE, Service, study_from_text

__all__ = ["create_app", "PANEL_ROWS"]

#: the panel's outputs: (record key, label, unit, format)
PANEL_ROWS = (
    ("x_max_mm", "x_max, the piezo-valve opening at the design point (eq 29)", "mm", ".5g"),
    ("qvr_max_lpm", "qvr_max, the pilot flow while moving (eq 30)", "L/min", ".4g"),
    ("q_null_lpm", "q_null, the null leakage", "L/min", ".4g"),
    ("stroke_margin_um", "stroke margin, L_max - x_max - x0 (eq 31)", "µm", ".4g"),
    ("force_margin_N", "force margin, F_b,max + k_rb x0 - F_flow0 (eq 32)", "N", ".4g"),
    ("meter_ratio", "meter ratio, d / (4 x_max) (eq 33)", "", ".4g"),
    ("g_fail_safe", "fail-safe margin, k_rb x0 - 1.2 F_flow0 (eq 34)", "", ".4g"),
    ("p_r_bar", "p_r, the pilot pressure at the design point", "bar", ".4g"),
)

_CSS = {
    "font-family": "system-ui, sans-serif",
    "max-width": "1400px",
    "margin": "0 auto",
    "padding": "8px 16px",
}
_BOX = {"border": "1px solid #ddd", "border-radius": "6px", "padding": "10px", "margin": "6px 0"}
_ERR = {"color": "#b00020", "font-weight": "bold"}


def _fmt(v, fmt: str) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "—"
    return format(v, fmt) if isinstance(v, (int, float)) else str(v)


def _json(obj, status: int = 200) -> Response:
    return Response(dumps(obj), status=status, mimetype="application/json")


def _error(message: str, status: int = 400) -> Response:
    return _json({"error": str(message).splitlines()[0] if message else "error"}, status)


def _slider(id_: str, lo: float, hi: float, value: float, label: str, unit: str):
    return html.Div(
        [
            html.Label(f"{label} [{unit}]", htmlFor=f"{id_}-field"),
            html.Div(
                [
                    html.Div(
                        dcc.Slider(
                            id=f"{id_}-slider",
                            min=lo,
                            max=hi,
                            value=value,
                            step=(hi - lo) / 1000,
                            marks=None,
                            allow_direct_input=False,
                            updatemode="drag",
                            tooltip={"always_visible": False},
                        ),
                        style={"flex": "1"},
                    ),
                    dcc.Input(
                        id=f"{id_}-field",
                        type="text",
                        value=f"{value:.6g}",
                        debounce=True,
                        style={"width": "7em"},
                    ),
                ],
                style={"display": "flex", "align-items": "center", "gap": "8px"},
            ),
        ]
    )


def _map_figure(sl: dict, point, bender: str) -> dict:
    """The feasibility map of the slice (plain plotly.js dict: no per-property validation); the
    hover shows the stroke margin (eq 31) of each cell."""
    z = sl["feasible"].astype(float).tolist()
    margin = [[round(float(m), 4) for m in row] for row in sl["stroke_margin_um"]]
    return {
        "data": [
            {
                "type": "heatmap",
                "x": [float(v) for v in sl["A_r0_mm2"]],
                "y": [float(v) for v in sl["d_mm"]],
                "z": z,
                "customdata": margin,
                "hovertemplate": "A_r0 %{x:.4g} mm², d %{y:.4g} mm<br>stroke margin %{customdata:.3g} µm"
                "<extra></extra>",
                "colorscale": [[0, "#f4c7c3"], [1, "#b7e1cd"]],
                "zmin": 0,
                "zmax": 1,
                "showscale": False,
            },
        ],
        "layout": {
            "title": {"text": f"Feasibility map, {bender} (green: every constraint met); click to move"},
            "xaxis": {"title": {"text": "A_r0 [mm²]"}},
            "yaxis": {"title": {"text": "d [mm]"}},
            "margin": {"l": 60, "r": 10, "t": 40, "b": 50},
            "height": 420,
            "showlegend": False,
            "uirevision": "map",
            # the current design: a shape, so that moving it redraws the shape only (relayout)
            "shapes": [
                {
                    "type": "circle",
                    "xref": "x",
                    "yref": "y",
                    "xsizemode": "pixel",
                    "ysizemode": "pixel",
                    "xanchor": point[0],
                    "yanchor": point[1],
                    "x0": -8,
                    "x1": 8,
                    "y0": -8,
                    "y1": 8,
                    "line": {"color": "#111", "width": 3},
                }
            ],
        },
    }


def _response_figure(result: dict, pinned: list) -> dict:
    """The step and sine responses of a simulation: spool position against the demand, with the
    requirement bands (overshoot limit, the ±2 % settling band) of each step."""
    data, shapes = [], []
    for t in result.get("tests", []):
        h = t.get("history") or {}
        if not h:
            continue
        data.append(
            {
                "type": "scatter",
                "x": h["t_ms"],
                "y": h["X_ref_mm"],
                "name": f"{t['label']} demand",
                "line": {"dash": "dot", "color": "#999"},
            }
        )
        data.append({"type": "scatter", "x": h["t_ms"], "y": h["X_mm"], "name": f"{t['label']} X"})
        s = t.get("step_mm")
        if s:
            for r in t.get("requirements", []):
                if r["metric"] == "overshoot_pct" and r["max"] is not None:
                    y = s * (1 + r["max"] / 100)
                    shapes.append(
                        {
                            "type": "line",
                            "xref": "paper",
                            "x0": 0,
                            "x1": 1,
                            "y0": y,
                            "y1": y,
                            "line": {"color": "#d62728", "dash": "dash", "width": 1},
                        }
                    )
            shapes.append(
                {
                    "type": "rect",
                    "xref": "paper",
                    "x0": 0,
                    "x1": 1,
                    "y0": s * 0.98,
                    "y1": s * 1.02,
                    "fillcolor": "rgba(44,160,44,0.12)",
                    "line": {"width": 0},
                }
            )
    return {
        "data": data,
        "layout": {
            "title": {
                "text": f"Full model: {result.get('label', '')} (controller {result.get('controller', '')})"
            },
            "xaxis": {"title": {"text": "t [ms]"}},
            "yaxis": {"title": {"text": "X [mm]"}},
            "shapes": shapes,
            "height": 420,
            "margin": {"l": 60, "r": 10, "t": 40, "b": 50},
        },
    }


def _tests_table(result: dict):
    rows = []
    for t in result.get("tests", []):
        reqs = t.get("requirements", [])
        failed = [r["requirement"] for r in reqs if r["verdict"] != "met"]
        m = t.get("metrics", {})
        key = "rise_time_ms" if t["kind"] == "step" else "phase_lag_deg"
        rows.append(
            html.Tr(
                [
                    html.Td(t["label"]),
                    html.Td("ok" if t["success"] else "FAILED"),
                    html.Td(f"{key} = {_fmt(m.get(key), '.4g')}"),
                    html.Td(
                        f"overshoot {_fmt(m.get('overshoot_pct'), '.3g')} %" if t["kind"] == "step" else ""
                    ),
                    html.Td("meets its requirements" if not failed else "misses: " + "; ".join(failed)),
                ]
            )
        )
    return html.Table([html.Tbody(rows)], className="tests")


def _pinned_table(pinned: list):
    if not pinned:
        return html.P("No pinned design: press Pin after a simulation to keep it here.")
    labels = sorted({t["label"] for p in pinned for t in p["tests"]})
    metrics = ("rise_time_ms", "overshoot_pct", "q_null_lpm", "phase_lag_deg")
    head = html.Tr([html.Th("")] + [html.Th(p["label"]) for p in pinned])
    body = [
        html.Tr([html.Th(k)] + [html.Td(_fmt(p["record"].get(k), ".4g")) for p in pinned])
        for k in ("stroke_margin_um", "qvr_max_lpm", "x_max_mm")
    ]
    for lab in labels:
        for m in metrics:
            vals = []
            for p in pinned:
                t = next((t for t in p["tests"] if t["label"] == lab), None)
                vals.append(_fmt((t or {}).get("metrics", {}).get(m), ".4g") if t else "")
            if any(v not in ("", "—") for v in vals):
                body.append(html.Tr([html.Th(f"{m} at {lab}")] + [html.Td(v) for v in vals]))
    return html.Table([html.Thead(head), html.Tbody(body)], className="pinned")


def _recommendation_card(rec: dict | None, files: dict):
    links = [
        html.A(name, href=url, target="_blank", style={"margin-right": "12px"}) for name, url in files.items()
    ]
    if not rec:
        return html.Div([html.P("No recommendation in this run."), html.Div(links)])
    from explorer.plots.recommendation_card import recommendation_block

    _title, body = recommendation_block(rec)
    return html.Div(
        [
            html.H4("Recommendation"),
            html.P(
                html.B((rec.get("sentences") or [""])[0].split(". ")[0].rstrip(".") + "."),
                className="recommendation-text",
            ),
            html.Iframe(
                srcDoc=f"<style>body{{font-family:system-ui;font-size:13px}}table{{border-collapse:collapse}}td,th{{border:1px solid #ccc;padding:2px 6px}}</style>{body}",
                style={"width": "100%", "height": "260px", "border": "0"},
            ),
            html.Div(links),
        ],
        className="recommendation",
    )


def create_app(service: Service) -> dash.Dash:
    """The Dash app (its Flask server is ``app.server``) over ``service``."""
    study = service.study
    src = service.source
    ds = study.design_space
    ref = next(iter(study.reference_designs), None)
    benders = [b.name for b in study.benders]
    bender0 = getattr(ref, "bender", None) or benders[0]
    if hasattr(bender0, "name"):
        bender0 = bender0.name
    A_lo, A_hi = float(ds.A_r0.min) * F["mm2"], float(ds.A_r0.max) * F["mm2"]
    d_lo, d_hi = float(ds.d.min) * F["mm"], float(ds.d.max) * F["mm"]
    A0 = getattr(ref, "A_r0", None)
    d0 = getattr(ref, "d", None)
    A0 = float(A0) * F["mm2"] if isinstance(A0, (int, float)) else (A_lo + A_hi) / 2
    d0 = float(d0) * F["mm"] if isinstance(d0, (int, float)) else (d_lo + d_hi) / 2
    x0_lo, x0_hi = 0.0, 200.0  # µm

    app = dash.Dash(__name__, title="explorer serve", update_title=None, serve_locally=True)
    stage_inputs = [
        html.Div(
            [
                html.Label(label, htmlFor=f"in-{s}-{k}", style={"width": "12em", "display": "inline-block"}),
                dcc.Input(
                    id=f"in-{s}-{k}",
                    type="text",
                    value=src.value(s, k, unit),
                    debounce=True,
                    style={"width": "9em"},
                ),
            ]
        )
        for s, k, unit, label in EDITABLE
    ]
    panel_rows = [
        html.Tr([html.Td(label), html.Td("", id=f"out-{key}", className="value"), html.Td(unit)])
        for key, label, unit, _ in PANEL_ROWS
    ]
    runs_note = (
        READ_ONLY_MESSAGE
        if src.read_only
        else "The study below runs on the server's pipeline and backend, in a queue."
    )
    app.layout = html.Div(
        [
            html.H2(f"Pilot-stage design explorer: {study.name}"),
            html.P(f"study: {study.source}" + (" (results directory, read-only)" if src.read_only else "")),
            html.Div(
                [
                    html.Div(
                        [
                            html.H3("Design"),
                            html.Label("bender", htmlFor="bender"),
                            dcc.Dropdown(id="bender", options=benders, value=bender0, clearable=False),
                            _slider("A_r0", A_lo, A_hi, A0, "A_r0, fixed-orifice area", "mm²"),
                            _slider("d", d_lo, d_hi, d0, "d, nozzle diameter", "mm"),
                            dcc.Checklist(
                                id="x0-rule",
                                options=[
                                    {
                                        "label": f" x0 from the study's rule ({ds.x0_rule or 'lowest value'})",
                                        "value": "rule",
                                    }
                                ],
                                value=["rule"],
                            ),
                            _slider("x0", x0_lo, x0_hi, 60.0, "x0, pre-compression", "µm"),
                            html.H4("Main stage and operating point"),
                            *stage_inputs,
                        ],
                        style={**_BOX, "flex": "1", "min-width": "340px"},
                    ),
                    html.Div(
                        [
                            html.H3("Margins and outputs (simplified model)"),
                            html.Div(id="panel-error", style=_ERR),
                            html.Table(html.Tbody(panel_rows), id="panel-table"),
                            html.P(id="violated"),
                            html.P(id="yield"),
                            dcc.Graph(id="map", config={"displaylogo": False}),
                            dcc.Store(id="map-key"),
                            dcc.Store(id="map-point"),
                            dcc.Store(id="map-moved"),
                        ],
                        style={**_BOX, "flex": "1.4", "min-width": "420px"},
                    ),
                ],
                style={"display": "flex", "gap": "12px", "flex-wrap": "wrap"},
            ),
            html.Div(
                [
                    html.H3("Simulate (full model, the study's tests)"),
                    html.Button("Simulate", id="simulate", n_clicks=0),
                    html.Button("Pin", id="pin", n_clicks=0, style={"margin-left": "8px"}),
                    html.Span(id="sim-status", style={"margin-left": "12px"}),
                    dcc.Store(id="sim-id"),
                    dcc.Store(id="sim-result"),
                    dcc.Store(id="pinned", data=[]),
                    dcc.Store(id="sim-shown"),
                    # always on: a poll that has nothing new sends nothing (PreventUpdate); an
                    # interval switched off and on again by two callbacks could stay off
                    dcc.Interval(id="sim-poll", interval=300),
                    html.Div(id="sim-tests"),
                    dcc.Graph(id="response", config={"displaylogo": False}),
                    html.H4("Pinned designs"),
                    html.Div(id="pinned-table"),
                ],
                style=_BOX,
            ),
            html.Div(
                [
                    html.H3("Run studies"),
                    html.P(runs_note),
                    dcc.Textarea(
                        id="study-text",
                        value=src.text,
                        style={"width": "100%", "height": "180px", "font-family": "monospace"},
                        readOnly=src.read_only,
                    ),
                    html.Button("Run", id="run", n_clicks=0, disabled=src.read_only),
                    html.Span(id="run-msg", style={"margin-left": "12px", **_ERR}),
                    dcc.Interval(id="runs-poll", interval=1000),
                    html.Div(id="runs"),
                ],
                style=_BOX,
            ),
        ],
        style=_CSS,
    )

    stage_ids = [f"in-{s}-{k}" for s, k, _u, _l in EDITABLE]

    @app.callback(
        [
            Output("A_r0-slider", "value"),
            Output("A_r0-field", "value"),
            Output("d-slider", "value"),
            Output("d-field", "value"),
            Output("x0-slider", "value"),
            Output("x0-field", "value"),
            Output("panel-error", "children"),
            *[Output(f"out-{key}", "children") for key, *_ in PANEL_ROWS],
            Output("violated", "children"),
            Output("yield", "children"),
            Output("map", "figure"),
            Output("map-key", "data"),
            Output("map-point", "data"),
        ],
        [
            Input("A_r0-slider", "value"),
            Input("A_r0-field", "value"),
            Input("d-slider", "value"),
            Input("d-field", "value"),
            Input("x0-slider", "value"),
            Input("x0-field", "value"),
            Input("x0-rule", "value"),
            Input("bender", "value"),
            Input("map", "clickData"),
            *[Input(i, "value") for i in stage_ids],
        ],
        State("map-key", "data"),
    )
    def panel(A_s, A_f, d_s, d_f, x_s, x_f, rule, bender, click, *stage_vals_and_key):
        *stage_vals, shown = stage_vals_and_key
        trig = dash.ctx.triggered_id
        n_out = 7 + len(PANEL_ROWS) + 5
        keep = [dash.no_update] * n_out

        def num(text, name):
            try:
                v = float(str(text).strip())
            except (TypeError, ValueError):
                raise ExplorerError(f"{name}: {str(text)[:40]!r} is not a number") from None
            if not math.isfinite(v):
                raise ExplorerError(f"{name}: {text!r} is not a finite number")
            return v

        try:
            A, d, x = A_s, d_s, x_s
            if trig == "A_r0-field":
                A = num(A_f, "A_r0 [mm²]")
            elif trig == "d-field":
                d = num(d_f, "d [mm]")
            elif trig == "x0-field":
                x = num(x_f, "x0 [µm]")
            elif trig == "map" and click and click.get("points"):
                A, d = float(click["points"][0]["x"]), float(click["points"][0]["y"])
            st = src.with_inputs({(s, k): v for (s, k, _u, _l), v in zip(EDITABLE, stage_vals)})
            x0 = None if "rule" in (rule or []) else x * 1e-6
            live = service.live(st, A / F["mm2"], d / F["mm"], bender, x0)
        except ExplorerError as exc:
            out = keep[:]
            out[6] = str(exc)
            return out
        except (ArithmeticError, ValueError, TypeError) as exc:  # a value the checks let through
            out = keep[:]
            out[6] = f"this design cannot be evaluated ({type(exc).__name__}: {str(exc)[:120]})"
            return out
        rec = live["record"]
        x_um = rec["x0_mm"] * 1e3
        violated = rec.get("violated") or []
        words = (
            "Every constraint of (31)–(34) is met."
            if not violated
            else "Violated: " + "; ".join(CONSTRAINT_MEANING.get(v, v) for v in violated) + "."
        )
        y = live["yield"]
        ytxt = "yield: —" if y is None else f"yield under the study's tolerances: {y * 100:.1f} %"
        key = f"{id(st)}|{bender}|{x0!r}"
        same = dash.no_update

        def changed(new, old):  # a control re-rendered only when its value changes (dcc.Slider
            return same if new == old else new  # re-renders cost the page ~10 ms each)

        return [
            changed(A, A_s),
            changed(f"{A:.6g}", A_f),
            changed(d, d_s),
            changed(f"{d:.6g}", d_f),
            changed(min(max(x_um, x0_lo), x0_hi), x_s),
            changed(f"{x_um:.6g}", x_f),
            "",
            *[_fmt(rec.get(k), fmt) for k, _l, _u, fmt in PANEL_ROWS],
            words,
            ytxt,
            # the map is sent again only when its slice changed; a move of the point alone is
            # drawn in the page (the clientside callback below: no heatmap redrawn)
            _map_figure(live["slice"], (A, d), bender) if key != shown else same,
            key,
            [A, d],
        ]

    app.clientside_callback(
        """function (pt) {
            const gd = document.querySelector('#map .js-plotly-plot');
            if (!(pt && gd && gd.layout && (gd.layout.shapes || []).length)) { return pt; }
            // plotly's own state first, so that any later redraw (zoom, resize) puts it here too
            gd.layout.shapes[0].xanchor = pt[0];
            gd.layout.shapes[0].yanchor = pt[1];
            const fl = gd._fullLayout || {}, xa = fl.xaxis, ya = fl.yaxis;
            const path = gd.querySelector('.shapelayer path[data-index="0"]');
            if (path && xa && ya && xa.c2p && ya.c2p) {
                // the circle's path moved in place, as plotly draws it (radius 8 px): a relayout
                // redraws the whole map (30-50 ms), this takes well under 1 ms
                const x = xa._offset + xa.c2p(pt[0]), y = ya._offset + ya.c2p(pt[1]);
                if (isFinite(x) && isFinite(y)) {
                    path.setAttribute('d', `M${x + 8},${y}A8,8 0 1,1 ${x},${y - 8}A8,8 0 0,1 ${x + 8},${y}Z`);
                    if (fl.shapes && fl.shapes[0]) { fl.shapes[0].xanchor = pt[0]; fl.shapes[0].yanchor = pt[1]; }
                    return pt;
                }
            }
            window.Plotly.relayout(gd, {'shapes[0].xanchor': pt[0], 'shapes[0].yanchor': pt[1]});
            return pt;
        }""",
        Output("map-moved", "data"),
        Input("map-point", "data"),
    )

    def _design_of(A, d, x_s, rule, bender, stage_vals):
        st = src.with_inputs({(s, k): v for (s, k, _u, _l), v in zip(EDITABLE, stage_vals)})
        x0 = None if "rule" in (rule or []) else x_s * 1e-6
        return st, A / F["mm2"], d / F["mm"], bender, x0

    @app.callback(
        [
            Output("sim-id", "data"),
            Output("sim-status", "children", allow_duplicate=True),
        ],
        Input("simulate", "n_clicks"),
        [
            State("A_r0-slider", "value"),
            State("d-slider", "value"),
            State("x0-slider", "value"),
            State("x0-rule", "value"),
            State("bender", "value"),
            *[State(i, "value") for i in stage_ids],
        ],
        prevent_initial_call=True,
    )
    def simulate(n, A, d, x_s, rule, bender, *stage_vals):
        try:
            sid = service.start_simulation(*_design_of(A, d, x_s, rule, bender, stage_vals))
        except ExplorerError as exc:
            return dash.no_update, f"error: {exc}"
        except (ArithmeticError, ValueError, TypeError) as exc:
            return dash.no_update, f"error: this design cannot be simulated ({type(exc).__name__})"
        return sid, "running…"

    @app.callback(
        [
            Output("sim-status", "children"),
            Output("sim-shown", "data"),
            Output("sim-result", "data"),
            Output("sim-tests", "children"),
            Output("response", "figure"),
        ],
        Input("sim-poll", "n_intervals"),
        [State("sim-id", "data"), State("sim-shown", "data"), State("pinned", "data")],
        prevent_initial_call=True,
    )
    def poll_simulation(_n, sid, shown, pinned):
        state = service.simulations.get(sid or "")
        if state is None or (sid == shown and state["status"] != "running"):
            raise dash.exceptions.PreventUpdate
        keep = dash.no_update
        if state["status"] == "running":
            text = f"{state.get('stage', '')}: {state.get('done', 0)} of {state.get('total', 0)} runs done"
            return text, keep, keep, keep, keep
        if state["status"] == "failed":
            return f"error: {state.get('error', '')}", sid, None, "", keep
        res = {k: state[k] for k in ("tests", "controller", "cached", "label", "record")}
        return (
            f"done: {len(res['tests'])} tests ({res['cached']} from the cache)",
            sid,
            res,
            _tests_table(res),
            _response_figure(res, pinned or []),
        )

    @app.callback(
        Output("pinned", "data"),
        Input("pin", "n_clicks"),
        [State("sim-result", "data"), State("pinned", "data")],
        prevent_initial_call=True,
    )
    def pin(_n, res, pinned):
        if not res:
            return dash.no_update
        pinned = [p for p in (pinned or []) if p["label"] != res["label"]]
        return (
            pinned
            + [
                {
                    "label": res["label"],
                    "tests": [{**t, "history": None} for t in res["tests"]],
                    "record": res["record"],
                }
            ]
        )[-6:]

    @app.callback(Output("pinned-table", "children"), Input("pinned", "data"))
    def pinned_table(pinned):
        return _pinned_table(pinned or [])

    @app.callback(
        Output("run-msg", "children"),
        Input("run", "n_clicks"),
        State("study-text", "value"),
        prevent_initial_call=True,
    )
    def run(_n, text):
        if src.read_only:
            return READ_ONLY_MESSAGE
        try:
            st, _data = study_from_text(text or "", "the page's study", src.base)
            service.jobs.submit(st, text)
        except ExplorerError as exc:
            return str(exc)
        return ""

    @app.callback(Output("runs", "children"), Input("runs-poll", "n_intervals"))
    def runs(_n):
        items = []
        for job in reversed(service.jobs.all()):
            j = job.to_json()
            p = j["progress"]
            head = f"{j['id']} ({j['study']}): {j['status']}"
            if j["status"] == "running":
                head += f", {p['simulations']} of about {p['expected']} simulations; {p['last_line']}"
            body = [html.B(head)]
            if j["status"] == "failed":
                body.append(html.Div(j["error"], style=_ERR))
            if j["status"] == "done":
                body.append(_recommendation_card(job.recommendation(), j["files"]))
            items.append(html.Div(body, className=f"job job-{j['status']}", style=_BOX))
        return items or html.P("No run yet.")

    _routes(app, service)
    return app


def _routes(app, service: Service) -> None:
    server = app.server

    @server.get("/api/evaluate")
    def api_evaluate():
        try:
            return _json(service.evaluate(request.args))
        except ExplorerError as exc:
            return _error(str(exc))

    @server.post("/api/simulate")
    def api_simulate():
        body = request.get_json(silent=True)
        if body is None:
            return _error("the request body is not JSON: send a JSON object (Content-Type: application/json)")
        try:
            return _json(service.simulate_api(body))
        except ExplorerError as exc:
            return _error(str(exc))

    @server.post("/api/runs")
    def api_runs():
        if service.source.read_only:
            return _error(READ_ONLY_MESSAGE, 409)
        body = request.get_json(silent=True)
        if body is None and request.get_data():
            return _error('the request body is not JSON: send {"study": TOML text} or nothing')
        body = body or {}
        if not isinstance(body, dict):
            return _error('the request body is a JSON object: {"study": TOML text}')
        text = body.get("study", service.source.text)
        try:
            if not text:
                raise ExplorerError(
                    'no study: send {"study": TOML text} (the server was started without a study file)'
                )
            st, _data = study_from_text(text, "the posted study", service.source.base)
            job = service.jobs.submit(st, text)
        except ExplorerError as exc:
            return _error(str(exc))
        return _json(job.to_json(), 202)

    @server.get("/api/runs")
    def api_runs_list():
        return _json([j.to_json() for j in service.jobs.all()])

    @server.get("/api/runs/<jid>")
    def api_run(jid):
        job = service.jobs.get(jid)
        if job is None:
            return _error(f"no run {jid[:40]!r}: GET /api/runs lists them", 404)
        return _json(job.to_json())

    @server.get("/runs/<jid>/<path:name>")
    def run_file(jid, name):
        job = service.jobs.get(jid)
        if job is None or job.status != "done":
            abort(404)
        return send_from_directory(job.out_dir, name)  # refuses paths outside the run's folder

    @server.route("/api/<path:rest>", methods=["GET", "POST", "PUT", "DELETE", "PATCH"])
    def api_unknown(rest):
        return _error(f"no endpoint /api/{rest[:80]}: /api/evaluate, /api/simulate, /api/runs", 404)

    @server.errorhandler(404)
    def not_found(_e):
        if request.path.startswith("/api/"):
            return _error(f"no endpoint {request.path[:80]}: /api/evaluate, /api/simulate, /api/runs", 404)
        return Response("not found", 404, mimetype="text/plain")

    @server.errorhandler(405)
    def not_allowed(_e):
        return _error(f"{request.method} is not allowed on {request.path[:80]}", 405)

    @server.errorhandler(Exception)
    def unexpected(exc):  # a bug, never the user's input: one line, no traceback
        from werkzeug.exceptions import HTTPException

        if isinstance(exc, HTTPException):
            return _error(exc.description or exc.name, exc.code or 400)
        app.logger.exception("explorer serve: unexpected error")
        return _error(f"internal error ({type(exc).__name__}); the server's log has the details", 500)
