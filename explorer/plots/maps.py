"""Design maps of the simplified model, for any study: the paper's Figures 4–8 and a
feasibility map over (A_r0, d).

The paper maps ([1], Section 4) read the design choice off five curves, each with the catalog
benders' limits drawn across them:

* :func:`x_max_map` — largest piezo-valve opening x_max vs A_r0 for several d, eq (29), each
  bender's remaining stroke L_max − x0 at each d dashed (constraint (31));
* :func:`meter_ratio_map` — nozzle-to-gap area ratio (π d²/4)/(π d x_max) vs d, eq (33), limit 1;
* :func:`flow_force_map` — flow force on the closed valve π d²/4 (p_P − p_T) vs d, eq (18) at
  x = 0, each bender's blocking force F_b,max dashed (constraint (32) without x0);
* :func:`qvr_max_map` — largest piezo-valve flow (q_v,r)max vs A_r0, eq (30);
* :func:`pressure_map` — pilot pressures p_l, p_r vs A_r0, eqs (28), (27).

:func:`feasibility_map` evaluates the constraints (31)–(34) with
:func:`explorer.physics.constraints.evaluate_arrays` on the study's (A_r0, d) grid, one bender and one x0 rule at
a time (a dropdown), colours the feasible region by stroke margin or by (q_v,r)max (buttons), and
shows on hover, for each infeasible point, every constraint's margin g (``g <= 0`` is feasible,
so a positive g is a violation) and the stroke shortfall. The hover comes from each cell's
``customdata`` and one ``hovertemplate`` a trace, and the arrays are float32, so the map weighs
about 0.3 MB for the paper's six benders.

All values are computed in SI and converted for display with :data:`explorer.core.units.DISPLAY_FACTOR`
only; axis labels come from :data:`explorer.core.units.NOMENCLATURE`.

References
----------
.. [1] P. Tamburrano et al., Energies 13(9) 2267, 2020. doi:10.3390/en13092267
"""

from __future__ import annotations

import numpy as np
import plotly.graph_objects as go

from explorer.core.units import DISPLAY_FACTOR, to_display
from explorer.physics.constraints import BIT, CONSTRAINTS, evaluate_arrays, x0_of_rule
from explorer.plots._style import base_layout, bender_colors, hover_line, typed_array, unit

__all__ = [
    "x_max_map",
    "meter_ratio_map",
    "flow_force_map",
    "qvr_max_map",
    "pressure_map",
    "paper_maps",
    "feasibility_map",
    "default_d_values",
    "default_A_r0_values",
    "X0_RULES",
]

#: x0 rules the feasibility map offers: eq (34) and the smallest x0 that meets eq (32)
X0_RULES = ("fail-safe", "minimum")

_RULE_TEXT = {"fail-safe": "fail-safe x0, eq (34)", "minimum": "minimum x0, eq (32)"}

#: what each constraint is, for hover text and the legend of the infeasible region
CONSTRAINT_TEXT = {
    "operating_point": "no operating point (p_r ≤ p_T), eqs (27)–(29)",
    "stroke": "stroke, eq (31)",
    "force": "force, eq (32)",
    "meter": "gap meters, eq (33)",
    "fail_safe": "fail-safe, eq (34)",
}

#: colour of the infeasible region by its dominant violated constraint
CONSTRAINT_COLOR = {
    "operating_point": "#4d4d4d",
    "stroke": "#f4a6a6",
    "force": "#a6c8f4",
    "meter": "#f4dca6",
    "fail_safe": "#c9a6f4",
}

_N_CURVE = 400  # points per curve of the paper maps


# ---- axes ---------------------------------------------------------------------------------


def _nice(values) -> np.ndarray:
    """Values rounded to 2 significant digits, unique, in order."""
    v = np.asarray(values, dtype=float)
    out = np.array([float(f"{x:.2g}") for x in v])
    return np.unique(out)


def default_d_values(study, n: int = 5) -> np.ndarray:
    """``n`` nozzle diameters across the study's d range, rounded to 2 digits [m]."""
    r = study.design_space.d
    return _nice(np.linspace(r.min, r.max, n)) if r.max > r.min else np.array([r.min])


def default_A_r0_values(study, n: int = 4) -> np.ndarray:
    """``n`` fixed-orifice areas across the part of the study's A_r0 range that has an operating
    point (above 1.1·A_r0,min), rounded to 2 digits [m^2]."""
    r = study.design_space.A_r0
    lo = max(r.min, 1.1 * study.stage().A_r0_min)
    hi = max(r.max, lo)
    return _nice(np.linspace(lo, hi, n)) if hi > lo else np.array([lo])


def _curve_A_r0(study, A_r0=None) -> np.ndarray:
    """A fine A_r0 axis over the study's range, holding A_r0,min (where p_r = p_T) when inside [m^2]."""
    if A_r0 is not None:
        return np.asarray(A_r0, dtype=float)
    r = study.design_space.A_r0
    a = np.linspace(r.min, r.max, _N_CURVE) if r.max > r.min else np.array([r.min])
    a_min = study.stage().A_r0_min
    if r.min < a_min < r.max:
        a = np.unique(np.append(a, a_min))
    return a


def _curve_d(study, d=None) -> np.ndarray:
    if d is not None:
        return np.asarray(d, dtype=float)
    r = study.design_space.d
    return np.linspace(r.min, r.max, _N_CURVE) if r.max > r.min else np.array([r.min])


def _model(stage, A_r0, d) -> dict:
    """Bender-independent outputs of the simplified model (any bender values do: only x_max,
    p_l, p_r, qvr_max, F_flow0 and meter_ratio are read)."""
    return evaluate_arrays(stage, A_r0, d, 1.0, 1.0, 1.0, 0.0)


def _grey_ramp(n: int) -> list:
    """``n`` line colours from black to mid grey-blue (curves; benders' limits take the palette)."""
    return [
        f"rgb({int(20 + 150 * t)},{int(30 + 140 * t)},{int(60 + 130 * t)})"
        for t in (np.linspace(0.0, 1.0, n) if n > 1 else [0.0])
    ]


def _fmt(name: str, si_value: float) -> str:
    return f"{to_display(name, si_value):.4g} {unit(name)}".strip()


def _limit_trace(x_range, y_si, name_q, bender, color, what) -> go.Scatter:
    """A dashed horizontal limit line across ``x_range`` (display units) at SI value ``y_si``."""
    y = float(to_display(name_q, y_si))
    return go.Scatter(
        x=list(x_range),
        y=[y, y],
        mode="lines",
        name=f"{bender} {what} = {y:.4g} {unit(name_q)}",
        line={"dash": "dash", "color": color, "width": 1.5},
        legendgroup="limits",
        hovertemplate=f"{bender}: {what} = {y:.4g} {unit(name_q)}<extra></extra>",
    )


# ---- the paper's maps ------------------------------------------------------------------------


def x_max_map(study, *, d=None, A_r0=None, x0_rule: str | None = None) -> go.Figure:
    """x_max vs A_r0 for several d, eq (29), against the stroke each bender leaves for it.

    The limit a design meets is constraint (31), x_max <= L_max − x0: for each bender and each
    curve's d a dashed line at L_max − x0(d), with x0 of the study's x0 rule (eq (34)'s fail-safe
    x0 when the study's x0 is a range of values, or ``x0_rule``). x0 grows as d², so the limit of
    a larger nozzle is lower.

    Parameters
    ----------
    study : explorer.inputs.study.Study
    d : nozzle diameters of the curves [m]; default :func:`default_d_values`
    A_r0 : the A_r0 axis [m^2]; default a fine grid over the study's range
    x0_rule : "fail-safe" (eq (34)) or "minimum" (eq (32)); default the study's rule, else
        "fail-safe"
    """
    stage = study.stage()
    A = _curve_A_r0(study, A_r0)
    D = default_d_values(study) if d is None else np.atleast_1d(np.asarray(d, dtype=float))
    rule = x0_rule or study.design_space.x0_rule or "fail-safe"
    if rule == "free":  # a free x0 is at least its lower bound: the limit of the most stroke left
        rule = "fail-safe" if study.fail_safe else "minimum"
    out = _model(stage, A[None, :], D[:, None])
    xa = to_display("A_r0", A)
    fig = go.Figure()
    finite_min = []
    ramp = _grey_ramp(len(D))
    for j, dj in enumerate(D):
        y = to_display("x_max", out["x_max"][j])
        if np.isfinite(y).any():
            finite_min.append(np.nanmin(y))
        fig.add_trace(
            go.Scatter(
                x=xa,
                y=y,
                mode="lines",
                name=f"d = {_fmt('d', dj)}",
                legendgroup="curves",
                line={"width": 2.2, "color": ramp[j]},
                hovertemplate=hover_line("A_r0", "x", "A_r0")
                + "<br>"
                + hover_line("x_max", "y", "x_max")
                + f"<br>d = {_fmt('d', dj)}<extra></extra>",
            )
        )
    colors = bender_colors(study.catalog.names)
    benders = list(study.benders)
    dashes = ("dash", "dot", "dashdot", "longdash", "longdashdot")
    limits = []
    x_ends = [float(xa.min()), float(xa.max())]
    for b in benders:
        x0 = np.atleast_1d(_x0_of_rule(stage, rule, D, b))
        for j, dj in enumerate(D):
            lim = float(to_display("x_max", b.L_max - x0[j]))
            limits.append(lim)
            fig.add_trace(
                go.Scatter(
                    x=x_ends,
                    y=[lim, lim],
                    mode="lines",
                    legendgroup=b.name,
                    showlegend=j == 0,
                    name=f"{b.name}: L_max − x0 ({rule}) at each d",
                    meta={"role": "limit", "bender": b.name, "d_mm": float(to_display("d", dj))},
                    line={"dash": dashes[j % len(dashes)], "color": colors[b.name], "width": 1.3},
                    hovertemplate=f"{b.name}, d = {_fmt('d', dj)}: L_max − x0 = {lim:.4g} {unit('x_max')}"
                    f"<br>(L_max {_fmt('x_max', b.L_max)}, x0 {_fmt('x0', x0[j])})<extra></extra>",
                )
            )
    for j, dj in enumerate(D):  # the key of the dash styles: which d each dashed line is for
        fig.add_trace(
            go.Scatter(
                x=[None],
                y=[None],
                mode="lines",
                legendgroup="limit-key",
                name=f"{dashes[j % len(dashes)]}: L_max − x0 at d = {_fmt('d', dj)}",
                meta={"role": "limit-key", "d_mm": float(to_display("d", dj))},
                line={"dash": dashes[j % len(dashes)], "color": "#555555", "width": 1.3},
                hoverinfo="skip",
            )
        )
    top = max(limits + finite_min + [0.0])
    fig.update_layout(
        **base_layout(
            "Largest piezo-valve opening x_max vs A_r0 (eq 29); dashed: the stroke each bender leaves, "
            f"L_max − x0 ({rule} x0, one line per d, eq 31)",
            "A_r0",
            "x_max",
        )
    )
    fig.update_yaxes(range=[0.0, 1.3 * top] if top > 0 else None)
    _mark_no_operating_point(fig, study)
    return fig


def _mark_no_operating_point(fig, study) -> None:
    """A dotted vertical line at A_r0,min, below which p_r <= p_T (no operating point)."""
    r = study.design_space.A_r0
    a_min = study.stage().A_r0_min
    if r.min <= a_min <= r.max:
        xv = float(to_display("A_r0", a_min))
        fig.add_vline(
            x=xv,
            line_dash="dot",
            line_color="#555555",
            annotation_text=f"no operating point below {xv:.3g} {unit('A_r0')}",
            annotation_position="top right",
            annotation_font_size=11,
        )


def meter_ratio_map(study, *, A_r0=None, d=None) -> go.Figure:
    """Nozzle-to-gap area ratio (π d²/4)/(π d x_max) = d/(4 x_max) vs d for several A_r0, eq (33).

    Constraint (33) asks for a ratio above 1 (the gap, not the nozzle, meters the flow).

    Parameters
    ----------
    study : explorer.inputs.study.Study
    A_r0 : fixed-orifice areas of the curves [m^2]; default :func:`default_A_r0_values`
    d : the d axis [m]; default a fine grid over the study's range
    """
    stage = study.stage()
    D = _curve_d(study, d)
    A = default_A_r0_values(study) if A_r0 is None else np.atleast_1d(np.asarray(A_r0, dtype=float))
    out = _model(stage, A[:, None], D[None, :])
    xd = to_display("d", D)
    ramps = _grey_ramp(len(A))
    fig = go.Figure()
    for i, ai in enumerate(A):
        fig.add_trace(
            go.Scatter(
                x=xd,
                y=out["meter_ratio"][i],
                mode="lines",
                name=f"A_r0 = {_fmt('A_r0', ai)}",
                line={"width": 2.2, "color": ramps[i]},
                hovertemplate=hover_line("d", "x", "d")
                + "<br>area ratio = %{y:.4g}"
                + f"<br>A_r0 = {_fmt('A_r0', ai)}<extra></extra>",
            )
        )
    fig.add_trace(
        go.Scatter(
            x=[xd.min(), xd.max()],
            y=[1.0, 1.0],
            mode="lines",
            name="limit of eq (33): ratio = 1",
            line={"dash": "dash", "color": "#d62728"},
            hovertemplate="eq (33) limit: ratio = 1<extra></extra>",
        )
    )
    fig.update_layout(
        **base_layout(
            "Nozzle-to-gap area ratio (π d²/4)/(π d x_max) vs d (eq 33); above 1 the gap meters the flow",
            "d",
            "meter_ratio",
        )
    )
    return fig


def flow_force_map(study, *, d=None) -> go.Figure:
    """Flow force on the closed valve π d²/4·(p_P − p_T) vs d, eq (18) at x = 0, with each bender's
    blocking force F_b,max as a dashed limit.

    Parameters
    ----------
    study : explorer.inputs.study.Study
    d : the d axis [m]; default a fine grid over the study's range
    """
    stage = study.stage()
    D = _curve_d(study, d)
    F0 = stage.F_flow0(D)
    xd = to_display("d", D)
    fig = go.Figure()
    fig.add_trace(
        go.Scatter(
            x=xd,
            y=to_display("F_flow0", F0),
            mode="lines",
            name="flow force at x = 0",
            line={"width": 2.5, "color": "#222222"},
            hovertemplate=hover_line("d", "x", "d")
            + "<br>"
            + hover_line("F_flow0", "y", "F_flow0")
            + "<extra></extra>",
        )
    )
    colors = bender_colors(study.catalog.names)
    for b in study.benders:
        fig.add_trace(
            _limit_trace((xd.min(), xd.max()), b.F_b_max, "F_flow0", b.name, colors[b.name], "F_b,max")
        )
    fig.update_layout(
        **base_layout(
            "Flow force on the closed piezo-valve vs d (eq 18 at x = 0); "
            "dashed: blocking force F_b,max of each bender",
            "d",
            "F_flow0",
        )
    )
    return fig


def qvr_max_map(study, *, A_r0=None) -> go.Figure:
    """Largest piezo-valve flow (q_v,r)max vs A_r0, eq (30) (where there is an operating point).

    Parameters
    ----------
    study : explorer.inputs.study.Study
    A_r0 : the A_r0 axis [m^2]; default a fine grid over the study's range
    """
    stage = study.stage()
    A = _curve_A_r0(study, A_r0)
    p_l, p_r, qvr, h, operating = stage.ar0_quantities(A)
    y = np.where(operating, to_display("qvr_max", qvr), np.nan)
    fig = go.Figure(
        go.Scatter(
            x=to_display("A_r0", A),
            y=y,
            mode="lines",
            name="(q_v,r)max",
            line={"width": 2.5},
            hovertemplate=hover_line("A_r0", "x", "A_r0")
            + "<br>"
            + hover_line("(q_v,r)max", "y", "qvr_max")
            + "<extra></extra>",
        )
    )
    fig.update_layout(**base_layout("Largest piezo-valve flow (q_v,r)max vs A_r0 (eq 30)", "A_r0", "qvr_max"))
    _mark_no_operating_point(fig, study)
    return fig


def pressure_map(study, *, A_r0=None) -> go.Figure:
    """Pilot pressures p_l (eq 28) and p_r (eq 27) vs A_r0, where there is an operating point.

    Parameters
    ----------
    study : explorer.inputs.study.Study
    A_r0 : the A_r0 axis [m^2]; default a fine grid over the study's range (holding A_r0,min)
    """
    stage = study.stage()
    A = _curve_A_r0(study, A_r0)
    p_l, p_r, qvr, h, operating = stage.ar0_quantities(A)
    # A_r0,min itself (p_r = p_T to rounding) belongs to the curve: it is where p_r reaches p_T
    keep = operating | np.isclose(p_r, stage.operating_point.tank_pressure, rtol=0.0, atol=1.0)
    xa = to_display("A_r0", A)
    fig = go.Figure()
    for name, p, sym in (("p_l", p_l, "p_l"), ("p_r", p_r, "p_r")):
        fig.add_trace(
            go.Scatter(
                x=xa,
                y=np.where(keep, to_display(name, p), np.nan),
                mode="lines",
                name=f"{sym}, eq " + ("(28)" if name == "p_l" else "(27)"),
                line={"width": 2.5},
                hovertemplate=hover_line("A_r0", "x", "A_r0")
                + "<br>"
                + hover_line(sym, "y", name)
                + "<extra></extra>",
            )
        )
    fig.update_layout(**base_layout("Pilot pressures p_l and p_r vs A_r0 (eqs 28, 27)", "A_r0", "p_l"))
    fig.update_yaxes(title_text=f"pilot pressure [{unit('p_l')}]", rangemode="tozero")
    _mark_no_operating_point(fig, study)
    return fig


def paper_maps(study, *, d=None, A_r0=None) -> dict:
    """The five maps of the paper's Section 4 for ``study``, in the paper's order.

    ``d`` (curves of the x_max map [m]) and ``A_r0`` (curves of the ratio map [m^2]) default to
    values spread over the study's ranges. Returns name -> plotly Figure: ``x_max``,
    ``meter_ratio``, ``flow_force``, ``qvr_max``, ``pressures``.
    """
    return {
        "x_max": x_max_map(study, d=d),
        "meter_ratio": meter_ratio_map(study, A_r0=A_r0),
        "flow_force": flow_force_map(study),
        "qvr_max": qvr_max_map(study),
        "pressures": pressure_map(study),
    }


# ---- feasibility map -----------------------------------------------------------------------


def _subsample(values: np.ndarray, n: int) -> np.ndarray:
    """At most ``n`` of ``values``, evenly spaced by index, first and last kept."""
    if values.size <= n:
        return values
    idx = np.unique(np.round(np.linspace(0, values.size - 1, n)).astype(int))
    return values[idx]


def _x0_of_rule(stage, rule, d, bender) -> np.ndarray:
    return x0_of_rule(stage, rule, d, bender.F_b_max, bender.k_rb, fail_safe=rule == "fail-safe")


def _fail_safe_for_rule(study, rule) -> bool:
    """Whether eq (34) is a constraint under ``rule``: the study's choice when it made one."""
    if study.constraints.fail_safe is not None:
        return bool(study.constraints.fail_safe)
    return rule == "fail-safe"


#: hover of an infeasible cell: every constraint's normalised margin g (g <= 0 is met, so a
#: positive g is a violation) and the physical shortfall of the stroke, from the cell's customdata
_INFEASIBLE_FIELDS = ("g_stroke", "g_force", "g_meter", "g_fail_safe", "stroke_short_um")
_INFEASIBLE_HOVER = (
    "infeasible (g > 0 is violated; grey: no operating point, p_r ≤ p_T):"
    "<br>stroke (31): g=%{customdata[0]:+.3g}, short %{customdata[4]:.3g} µm"
    "<br>force (32): g=%{customdata[1]:+.3g}"
    "<br>meter (33): g=%{customdata[2]:+.3g}"
    "<br>fail-safe (34): g=%{customdata[3]:+.3g}"
)
#: hover of a feasible cell, from its customdata
_FEASIBLE_FIELDS = ("stroke_margin_um", "qvr_max_lpm", "force_margin_N", "x_max_mm", "x0_mm")
_FEASIBLE_HOVER = (
    "✓ stroke margin %{customdata[0]:.3g} µm<br>(q_v,r)max %{customdata[1]:.4g} L/min"
    "<br>force margin %{customdata[2]:.3g} N"
    "<br>x_max %{customdata[3]:.4g} mm, x0 %{customdata[4]:.4g} mm"
)


def _cell_data(o: dict, feasible: bool) -> np.ndarray:
    """customdata of the feasible (or infeasible) cells, (n_d, n_A, fields) float32, NaN in the
    other cells; display units. A cell with no operating point has NaN g values (none is
    defined there) and is coloured as such."""
    f = DISPLAY_FACTOR
    mask = o["feasible"] if feasible else ~o["feasible"]
    if feasible:
        cols = [
            o["stroke_margin"] * f["um"],
            o["qvr_max"] * f["lpm"],
            o["force_margin"],
            o["x_max"] * f["mm"],
            o["x0"] * f["mm"],
        ]
    else:
        cols = [o["g_stroke"], o["g_force"], o["g_meter"], o["g_fail_safe"], -o["stroke_margin"] * f["um"]]
    no_op = o["violated_bits"] & BIT["operating_point"] != 0
    cols = [np.where(mask & (feasible | ~no_op), np.broadcast_to(c, mask.shape), np.nan) for c in cols]
    return np.stack(cols, axis=-1).astype(np.float32)


def _dominant(o: dict) -> np.ndarray:
    """Index into CONSTRAINTS of the violated constraint with the largest g (−1 if feasible)."""
    bits = o["violated_bits"]
    g = np.stack(
        [np.where(bits & BIT[n], np.nan_to_num(o[f"g_{n}"], nan=np.inf), -np.inf) for n in CONSTRAINTS]
    )
    dom = np.argmax(g, axis=0)
    return np.where(bits == 0, -1, dom)


def _f32(z: np.ndarray) -> np.ndarray:
    """A display array as float32 (plotly writes it as a typed array: 4 bytes a value)."""
    return np.asarray(z, dtype=np.float32)


def _design_point(chosen):
    """(A_r0 [m^2], d [m], bender name, label) of a chosen design: an explorer.api.Design, or a
    mapping / table row with A_r0_mm2, d_mm and bender."""
    if chosen is None:
        return None
    if hasattr(chosen, "bender") and hasattr(chosen, "A_r0") and hasattr(chosen.bender, "name"):
        return float(chosen.A_r0), float(chosen.d), chosen.bender.name, chosen.label
    get = chosen.get if hasattr(chosen, "get") else lambda k, default=None: getattr(chosen, k, default)
    A = float(get("A_r0_mm2")) / DISPLAY_FACTOR["mm2"]
    D = float(get("d_mm")) / DISPLAY_FACTOR["mm"]
    name = str(get("bender"))
    rank = get("rank", None)
    text = f"{name} A_r0={A * DISPLAY_FACTOR['mm2']:.4g} mm² d={D * DISPLAY_FACTOR['mm']:.4g} mm"
    if rank is not None:
        text = f"rank {int(rank)}: " + text
    return A, D, name, text


def feasibility_map(
    study,
    result=None,
    *,
    chosen=None,
    recommended=None,
    references=None,
    x0_rules=X0_RULES,
    color: str = "stroke_margin",
    max_A_r0: int = 61,
    max_d: int = 51,
) -> go.Figure:
    """Feasibility over (A_r0, d), one bender and one x0 rule at a time (dropdown).

    Parameters
    ----------
    study : explorer.inputs.study.Study
        Its design space gives the grid (subsampled to at most ``max_A_r0`` × ``max_d`` points,
        keeping grid values) and the benders.
    result : explorer.api.StudyResult, optional
        Its top-k designs are marked (in the views of the study's own x0 rule), and its best
        design is the default ``chosen``.
    chosen : explorer.api.Design, or a row / mapping with ``A_r0_mm2, d_mm, bender``, optional
        Highlighted (a star) in its bender's views. ``False`` for none; by default the run's
        recommendation when the caller passes it, else the best ranked design.
    recommended : a mapping with ``A_r0_mm2, d_mm, bender``, optional
        The run's recommended design: the star when ``chosen`` is not given, labelled as that.
    references : pandas DataFrame, optional
        The study's reference designs (design-table rows with ``name``), marked in their bender's views.
    x0_rules : the x0 rules offered in the dropdown ("fail-safe", eq (34); "minimum", eq (32))
    color : "stroke_margin" or "qvr_max": the initial colouring of the feasible region (buttons
        switch between the two)

    Returns
    -------
    plotly Figure. Hovering an infeasible point lists each violated constraint with its margin g
    (``g <= 0`` is feasible) and the shortfall; the infeasible region is coloured by the
    constraint with the largest g.
    """
    if color not in ("stroke_margin", "qvr_max"):
        raise ValueError(f"color {color!r} is not allowed; choose 'stroke_margin' or 'qvr_max'")
    for rule in x0_rules:
        if rule not in X0_RULES:
            raise ValueError(f"unknown x0 rule {rule!r}; choose one of {', '.join(X0_RULES)}")
    stage = study.stage()
    ds = study.design_space
    A = _subsample(np.asarray(ds.A_r0.values(), dtype=float), max_A_r0)
    D = _subsample(np.asarray(ds.d.values(), dtype=float), max_d)
    xa, yd = to_display("A_r0", A), to_display("d", D)
    benders = list(study.benders)

    star = "chosen design"
    if chosen is None and result is not None and len(result.ranked):
        # the run's recommendation when there is one, else the sweep's nominal best, named as that
        chosen, star = recommended, "recommended design"
        if chosen is None:
            chosen, star = result.ranked.iloc[0], "nominal best of the sweep (rank 1)"
    elif chosen is None and recommended is not None:
        chosen, star = recommended, "recommended design"
    refs = references
    point = _design_point(chosen) if chosen is not False else None
    top = result.top if result is not None else None
    study_rule = ds.x0_rule
    if study_rule == "free":  # a free x0's designs are marked on the view of its lower bound
        study_rule = "fail-safe" if study.fail_safe else "minimum"

    fig = go.Figure()
    views = []  # (label, title, [trace indices])
    feasible_idx = []  # trace index of each view's feasible heatmap
    z_by_color = {"stroke_margin": [], "qvr_max": []}
    # a stepped scale: constraint index i (zmin -0.5, zmax n-0.5) falls in flat colour band i
    stepped = []
    n_c = len(CONSTRAINTS)
    for i, n in enumerate(CONSTRAINTS):
        stepped += [(i / n_c, CONSTRAINT_COLOR[n]), ((i + 1) / n_c, CONSTRAINT_COLOR[n])]
    bar_title = {
        "stroke_margin": f"stroke margin [{unit('stroke_margin')}]",
        "qvr_max": f"(q_v,r)max [{unit('qvr_max')}]",
    }
    for rule in x0_rules:
        fs = _fail_safe_for_rule(study, rule)
        for b in benders:
            x0 = _x0_of_rule(stage, rule, D, b)
            o = evaluate_arrays(
                stage, A[None, :], D[:, None], b.L_max, b.F_b_max, b.k_rb, x0[:, None], fail_safe=fs
            )
            o = {k: np.broadcast_to(v, o["feasible"].shape) for k, v in o.items()}
            cd_ok, cd_bad = _cell_data(o, True), _cell_data(o, False)
            z_sm = _f32(np.where(o["feasible"], to_display("stroke_margin", o["stroke_margin"]), np.nan))
            z_q = _f32(np.where(o["feasible"], to_display("qvr_max", o["qvr_max"]), np.nan))
            z_by_color["stroke_margin"].append(z_sm)
            z_by_color["qvr_max"].append(z_q)
            dom = _dominant(o).astype(float)
            dom[dom < 0] = np.nan
            vlabel = f"{b.name} · {_RULE_TEXT[rule]}"
            idx = []
            hover_xy = hover_line("A_r0", "x", "A_r0") + "<br>" + hover_line("d", "y", "d") + "<br>"
            idx.append(len(fig.data))
            # hover from customdata + one template a trace (no string per cell: the page stays light)
            fig.add_trace(
                go.Heatmap(
                    x=xa,
                    y=yd,
                    z=_f32(dom),
                    customdata=cd_bad,
                    zmin=-0.5,
                    zmax=n_c - 0.5,
                    colorscale=stepped,
                    showscale=False,
                    hoverongaps=False,
                    name="infeasible",
                    meta={"fields": list(_INFEASIBLE_FIELDS)},
                    hovertemplate=hover_xy + _INFEASIBLE_HOVER + f"<extra>{vlabel}</extra>",
                    visible=False,
                )
            )
            idx.append(len(fig.data))
            feasible_idx.append(len(fig.data))
            fig.add_trace(
                go.Heatmap(
                    x=xa,
                    y=yd,
                    z=z_sm if color == "stroke_margin" else z_q,
                    customdata=cd_ok,
                    colorscale="Viridis",
                    hoverongaps=False,
                    name="feasible",
                    meta={"fields": list(_FEASIBLE_FIELDS)},
                    colorbar={"title": {"text": bar_title[color]}, "x": 1.02},
                    hovertemplate=hover_xy + _FEASIBLE_HOVER + f"<extra>{vlabel}</extra>",
                    visible=False,
                )
            )
            if top is not None and (study_rule is None or study_rule == rule):
                t = top[top["bender"] == b.name]
                if len(t):
                    idx.append(len(fig.data))
                    fig.add_trace(
                        go.Scatter(
                            x=t["A_r0_mm2"],
                            y=t["d_mm"],
                            mode="markers+text",
                            text=[str(r) for r in t["rank"]],
                            textposition="top center",
                            textfont={"size": 10},
                            name=f"top {len(top)} designs of the sweep (nominal rank)",
                            marker={
                                "symbol": "circle-open",
                                "size": 11,
                                "color": "#000000",
                                "line": {"width": 2},
                            },
                            customdata=np.stack(
                                [t["rank"], t["qvr_max_lpm"], t["stroke_margin_um"], t["x0_mm"]], axis=1
                            ),
                            hovertemplate="rank %{customdata[0]}<br>"
                            + hover_line("A_r0", "x", "A_r0")
                            + "<br>"
                            + hover_line("d", "y", "d")
                            + "<br>(q_v,r)max = %{customdata[1]:.4g} L/min"
                            "<br>stroke margin = %{customdata[2]:.3g} µm<br>x0 = %{customdata[3]:.4g} mm"
                            f"<extra>{b.name}</extra>",
                            visible=False,
                        )
                    )
            if refs is not None and len(refs[refs["bender"] == b.name]):  # [[reference_designs]]
                r = refs[refs["bender"] == b.name]
                idx.append(len(fig.data))
                fig.add_trace(
                    go.Scatter(
                        x=r["A_r0_mm2"],
                        y=r["d_mm"],
                        mode="markers+text",
                        text=list(r["name"]),
                        textposition="bottom center",
                        name="reference design",
                        marker={
                            "symbol": "diamond",
                            "size": 13,
                            "color": "#ff4fa3",
                            "line": {"width": 1.5, "color": "#000000"},
                        },
                        hovertemplate="reference %{text}<extra></extra>",
                        visible=False,
                    )
                )
            if point is not None and point[2] == b.name:
                idx.append(len(fig.data))
                fig.add_trace(
                    go.Scatter(
                        x=[to_display("A_r0", point[0])],
                        y=[to_display("d", point[1])],
                        mode="markers",
                        name=star,
                        marker={
                            "symbol": "star",
                            "size": 20,
                            "color": "#ffd400",
                            "line": {"width": 1.5, "color": "#000000"},
                        },
                        hovertemplate=f"{star}: {point[3]}<extra></extra>",
                        visible=False,
                    )
                )
            views.append((vlabel, f"Feasibility over (A_r0, d): {b.name}, {_RULE_TEXT[rule]}", idx))

    # legend swatches of the infeasible region, always visible
    for n in CONSTRAINTS:
        fig.add_trace(
            go.Scatter(
                x=[None],
                y=[None],
                mode="markers",
                name=f"infeasible: {CONSTRAINT_TEXT[n]}",
                marker={"symbol": "square", "size": 12, "color": CONSTRAINT_COLOR[n]},
                hoverinfo="skip",
                visible=True,
            )
        )
    n_traces = len(fig.data)
    legend_idx = list(range(n_traces - len(CONSTRAINTS), n_traces))

    def visibility(v: int) -> list:
        vis = [False] * n_traces
        for i in views[v][2] + legend_idx:
            vis[i] = True
        return vis

    active = 0
    if point is not None:
        for v, (lbl, _, _) in enumerate(views):
            if lbl.startswith(point[2] + " ") and (
                study_rule is None or _RULE_TEXT.get(study_rule, "") in lbl
            ):
                active = v
                break
    for i, on in enumerate(visibility(active)):
        fig.data[i].visible = on

    buttons = [
        {"label": lbl, "method": "update", "args": [{"visible": visibility(v)}, {"title.text": title}]}
        for v, (lbl, title, _) in enumerate(views)
    ]
    color_buttons = [
        {
            "label": f"colour: {bar_title[c]}",
            "method": "restyle",
            "args": [
                {
                    "z": [typed_array(z) for z in z_by_color[c]],
                    "colorbar.title.text": [bar_title[c]] * len(feasible_idx),
                },
                feasible_idx,
            ],
        }
        for c in ("stroke_margin", "qvr_max")
    ]
    fig.update_layout(**base_layout(views[active][1] if views else "Feasibility over (A_r0, d)", "A_r0", "d"))
    fig.update_layout(
        height=640,
        margin={"l": 70, "r": 30, "t": 120, "b": 60},
        legend={"orientation": "h", "y": -0.15, "x": 0.0},
        updatemenus=[
            {
                "type": "dropdown",
                "buttons": buttons,
                "active": active,
                "x": 0.0,
                "xanchor": "left",
                "y": 1.13,
                "yanchor": "top",
                "showactive": True,
            },
            {
                "type": "buttons",
                "direction": "right",
                "buttons": color_buttons,
                "active": 0 if color == "stroke_margin" else 1,
                "x": 0.45,
                "xanchor": "left",
                "y": 1.13,
                "yanchor": "top",
                "showactive": True,
            },
        ],
    )
    return fig
