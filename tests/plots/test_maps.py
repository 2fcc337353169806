"""The maps carry the model's numbers and the paper's published trends (docs/model.md, "Published
trends of the maps (Figures 4–8)"); the feasibility map's hover says which constraint fails and by
how much (explorer.plots.maps)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("plotly")

from explorer.physics.constraints import evaluate_arrays  # noqa: E402
from explorer.plots import maps  # noqa: E402


@pytest.fixture(scope="module")
def feas(study, result):
    return maps.feasibility_map(study, result)


def _trace(fig, name_start):
    hits = [t for t in fig.data if (t.name or "").startswith(name_start)]
    assert len(hits) == 1, [t.name for t in fig.data]
    return hits[0]


# ---- the paper maps: published values and trends ---------------------------------------------


def test_x_max_minimum_is_flat_near_0175_and_scales_as_one_over_d(study):
    fig = maps.x_max_map(study, d=[0.5e-3, 1e-3, 1.5e-3])
    curves = [t for t in fig.data if t.name.startswith("d = ")]
    assert len(curves) == 3
    for t in curves:
        x, y = np.asarray(t.x), np.asarray(t.y, dtype=float)
        a_min = x[np.nanargmin(y)]
        # docs/model.md: the equations put the minimum near 0.175 mm² (the paper says 0.15); 400-point
        # grid over 0.05-0.4 mm² -> spacing 0.0009 mm²
        assert 0.165 <= a_min <= 0.185
        # flat: within 1 % of the minimum from 0.147 to 0.212 mm² (printed to 3 digits)
        band = (x >= 0.150) & (x <= 0.209)
        assert np.nanmax(y[band]) <= 1.01 * np.nanmin(y)
    y05, y10 = (np.asarray(curves[i].y, dtype=float) for i in (0, 1))
    ok = np.isfinite(y05)
    np.testing.assert_allclose(y05[ok], 2.0 * y10[ok], rtol=1e-12)  # x_max ∝ 1/d exactly


def test_x_max_map_reproduces_table3_and_draws_each_benders_L_max_minus_x0(study):
    """Issue 15 item 11: the limit drawn is L_max − x0 (constraint (31)), the fail-safe x0 of each
    bender at each curve's d, not L_max alone."""
    fig = maps.x_max_map(study, d=[0.5e-3, 1e-3], A_r0=[0.1e-6])
    t = fig.data[1]
    # Table 3: x_max = 0.05406 mm at A_r0 = 0.1 mm², d = 1 mm (printed to 4 digits)
    np.testing.assert_allclose(t.y[0], 0.05406, atol=5e-6)
    limits = [tr for tr in fig.data if (tr.meta or {}).get("role") == "limit"]
    assert [tr.meta["bender"] for tr in limits[::2]] == list(study.benders.names)
    assert [tr.name.split(":")[0] for tr in limits if tr.showlegend] == list(study.benders.names)
    # CMBR08 (catalog: L_max 115 µm, k_rb 0.34 N/µm), eq (34) by hand: x0 = 1.2 π d²/4 Δp / k_rb
    lim = {tr.meta["d_mm"]: tr.y[0] for tr in limits if tr.meta["bender"] == "CMBR08"}
    for d_mm in (0.5, 1.0):
        x0_mm = 1.2 * np.pi / 4 * (d_mm * 1e-3) ** 2 * (210e5 - 1e5) / 0.34e6 * 1e3
        assert lim[d_mm] == pytest.approx(0.115 - x0_mm, rel=1e-9)
    assert lim[1.0] == pytest.approx(0.115 - 0.058, abs=5e-4)  # the paper's x0 = 0.058 mm at 1 mm
    assert fig.layout.xaxis.title.text.endswith("[mm²]") and fig.layout.yaxis.title.text.endswith("[mm]")
    assert "mm²" in t.hovertemplate and "x_max" in t.hovertemplate


def test_pressures_reach_tank_near_0063_and_match_table3(study):
    fig = maps.pressure_map(study)
    pl, pr = fig.data
    x = np.asarray(pr.x)
    y = np.asarray(pr.y, dtype=float)
    first = np.flatnonzero(np.isfinite(y))[0]
    # docs/model.md: p_l and p_r reach zero near 0.062-0.064 mm²
    assert 0.062 <= x[first] <= 0.064
    assert y[first] == pytest.approx(1.0, abs=0.01)  # p_r = p_T = 1 bar there

    # steep below 0.15 mm²: p_r rises more from 0.07 to 0.10 than from 0.15 to 0.40 mm²
    def at(a):
        return np.interp(a, x[first:], y[first:])

    assert at(0.10) - at(0.07) > at(0.40) - at(0.15)
    fig3 = maps.pressure_map(study, A_r0=[0.1e-6])
    # Table 3: p_l = 129.6 bar, p_r = 119.4 bar (printed to 4 digits)
    np.testing.assert_allclose(fig3.data[0].y[0], 129.6, atol=0.05)
    np.testing.assert_allclose(fig3.data[1].y[0], 119.4, atol=0.05)


def test_qvr_max_grows_with_A_r0_and_matches_table3(study):
    t = maps.qvr_max_map(study).data[0]
    y = np.asarray(t.y, dtype=float)
    y = y[np.isfinite(y)]
    assert np.all(np.diff(y) > 0)
    # Table 3: (q_v,r)max = 1.190 L/min at A_r0 = 0.1 mm² (printed to 4 digits)
    np.testing.assert_allclose(maps.qvr_max_map(study, A_r0=[0.1e-6]).data[0].y[0], 1.190, atol=5e-4)


def test_flow_force_exceeds_every_blocking_force_above_154_mm(study):
    fig = maps.flow_force_map(study)
    f = fig.data[0]
    fb = max(b.F_b_max for b in study.benders)
    d_cross = np.interp(fb, np.asarray(f.y), np.asarray(f.x))
    # docs/model.md: above about 1.54 mm (the paper says 1.5)
    assert d_cross == pytest.approx(1.54, abs=0.005)
    # Table 3: 16.4 N at d = 1 mm
    np.testing.assert_allclose(maps.flow_force_map(study, d=[1e-3]).data[0].y[0], 16.4, atol=0.05)
    assert len([t for t in fig.data if "F_b,max" in t.name]) == len(study.benders)


def test_meter_ratio_at_half_mm_is_about_115(study):
    fig = maps.meter_ratio_map(study, A_r0=[0.1e-6], d=[0.5e-3])
    # docs/model.md: at d = 0.5 mm the ratio is about 1.15 (A_r0 = 0.1 mm²), near the limit 1 of (33)
    assert fig.data[0].y[0] == pytest.approx(1.15, abs=0.01)
    assert _trace(fig, "limit of eq (33)").y == (1.0, 1.0)


def test_paper_maps_for_any_study(study):
    other = study.replace(
        design_space=study.design_space.__class__(
            A_r0=study.design_space.A_r0.__class__(0.08e-6, 0.3e-6, 12),
            d=study.design_space.d.__class__(0.6e-3, 1.2e-3, 7),
            benders=("CMBR05", "CMBR08"),
        )
    )
    figs = maps.paper_maps(other)
    assert list(figs) == ["x_max", "meter_ratio", "flow_force", "qvr_max", "pressures"]
    lims = [t.meta["bender"] for t in figs["x_max"].data if (t.meta or {}).get("role") == "limit"]
    assert lims == ["CMBR05"] * 5 + ["CMBR08"] * 5  # one line per bender and curve d
    d_curves = [t.name for t in figs["x_max"].data if t.name.startswith("d = ")]
    assert d_curves[0] == "d = 0.6 mm" and d_curves[-1] == "d = 1.2 mm"


# ---- feasibility map ---------------------------------------------------------------------------


def _views(fig):
    return fig.layout.updatemenus[0].buttons


def test_feasibility_map_has_a_view_per_bender_and_rule(study, feas):
    views = _views(feas)
    names = list(study.benders.names)
    assert [b.label for b in views] == [
        f"{n} · {r}" for r in ("fail-safe x0, eq (34)", "minimum x0, eq (32)") for n in names
    ]
    for b in views:
        vis = b.args[0]["visible"]
        shown = [t for t, v in zip(feas.data, vis) if v]
        heat = [t for t in shown if t.type == "heatmap"]
        assert [t.name for t in heat] == ["infeasible", "feasible"]
        assert all(b.label in t.hovertemplate for t in heat)


def test_feasibility_values_are_those_of_evaluate_arrays(study, feas):
    """The CMBR08 fail-safe view: z = stroke margin [µm] where feasible; hover text of an
    infeasible cell gives each violated constraint with its g."""
    stage = study.stage()
    b = study.catalog["CMBR08"]
    view = next(v for v in _views(feas) if v.label.startswith("CMBR08 · fail-safe"))
    shown = [t for t, on in zip(feas.data, view.args[0]["visible"]) if on and t.type == "heatmap"]
    bad, ok = shown
    A = np.asarray(ok.x) / 1e6  # display mm² -> m² for the check
    D = np.asarray(ok.y) / 1e3
    x0 = stage.x0_failsafe(D, b.k_rb)
    o = evaluate_arrays(
        stage, A[None, :], D[:, None], b.L_max, b.F_b_max, b.k_rb, x0[:, None], fail_safe=True
    )
    z = np.asarray(ok.z, dtype=float)
    np.testing.assert_array_equal(np.isfinite(z), o["feasible"])
    # drawn as float32 (the page stays light): 7 significant digits
    np.testing.assert_allclose(z[o["feasible"]], o["stroke_margin"][o["feasible"]] * 1e6, rtol=1e-6)
    assert o["feasible"].any() and (~o["feasible"]).any()
    # an infeasible cell that violates the stroke constraint: its hover (customdata through the
    # trace's hovertemplate, issue 15 item 8: no string per cell) states g_stroke and the shortfall
    assert bad.text is None and ok.text is None
    j, i = np.argwhere(o["violated_bits"] & 2)[len(np.argwhere(o["violated_bits"] & 2)) // 2]
    cd = np.asarray(bad.customdata, dtype=float)[j, i]
    fields = list(bad.meta["fields"])
    assert "stroke (31): g=%{customdata[" + str(fields.index("g_stroke")) + "]" in bad.hovertemplate
    assert "short %{customdata[" + str(fields.index("stroke_short_um")) + "]:.3g} µm" in bad.hovertemplate
    assert cd[fields.index("g_stroke")] == pytest.approx(o["g_stroke"][j, i], rel=1e-6)
    assert cd[fields.index("stroke_short_um")] == pytest.approx(-o["stroke_margin"][j, i] * 1e6, rel=1e-6)
    assert not np.isfinite(np.asarray(ok.customdata, dtype=float)[j, i]).any()
    # a feasible cell: its customdata holds its qvr_max [L/min]
    jf, i_f = np.argwhere(o["feasible"])[0]
    f_fields = list(ok.meta["fields"])
    assert np.asarray(ok.customdata, dtype=float)[jf, i_f][f_fields.index("qvr_max_lpm")] == pytest.approx(
        o["qvr_max"][jf, i_f] * 6e4, rel=1e-6
    )
    # no operating point at the smallest A_r0 (0.05 mm² < 0.0636 mm²): coloured as such, no g shown
    assert (
        o["violated_bits"][0, 0] & 1 and not np.isfinite(np.asarray(bad.customdata, dtype=float)[0, 0]).any()
    )
    assert "no operating point" in bad.hovertemplate


def test_cmbr03_has_too_little_stroke_everywhere(study, feas):
    """docs/model.md: CMBR03 has too little stroke for every d and A_r0 (both x0 rules)."""
    for v in _views(feas):
        if not v.label.startswith("CMBR03"):
            continue
        ok = [t for t, on in zip(feas.data, v.args[0]["visible"]) if on and t.name == "feasible"][0]
        assert not np.isfinite(np.asarray(ok.z, dtype=float)).any()
        bad = [t for t, on in zip(feas.data, v.args[0]["visible"]) if on and t.name == "infeasible"][0]
        g_stroke = np.asarray(bad.customdata, dtype=float)[..., list(bad.meta["fields"]).index("g_stroke")]
        operating = np.isfinite(g_stroke)  # cells with an operating point carry their g
        assert operating.any() and (g_stroke[operating] > 0).all()


def test_top_k_marked_and_chosen_design_highlighted(study, result, feas):
    top = result.top
    marks = [t for t in feas.data if (t.name or "").startswith(f"top {len(top)} designs")]
    assert sum(len(t.x) for t in marks) == len(top)
    star = [
        t for t in feas.data if t.name == "nominal best of the sweep (rank 1)"
    ]  # no run: no recommendation
    best = result.ranked.iloc[0]
    assert star and all(
        t.x[0] == pytest.approx(best.A_r0_mm2) and t.y[0] == pytest.approx(best.d_mm) for t in star
    )
    # the initial view is the chosen design's bender under the study's x0 rule, star visible
    active = feas.layout.updatemenus[0].active
    assert _views(feas)[active].label == f"{best.bender} · fail-safe x0, eq (34)"
    assert any(t.visible for t in star)


def _typed(spec) -> np.ndarray:
    """A plotly.js typed-array spec back as an array (what the browser decodes)."""
    import base64

    a = np.frombuffer(base64.b64decode(spec["bdata"]), dtype=np.dtype(spec["dtype"]).newbyteorder("<"))
    return a.reshape([int(n) for n in spec["shape"].split(",")]) if "shape" in spec else a


def test_colour_buttons_switch_between_stroke_margin_and_qvr(study, result, feas):
    stroke_btn, qvr_btn = feas.layout.updatemenus[1].buttons
    idx = qvr_btn.args[1]
    assert len(idx) == len(_views(feas))
    assert all(feas.data[i].name == "feasible" for i in idx)
    z_q, z_s = (_typed(b.args[0]["z"][0]) for b in (qvr_btn, stroke_btn))  # float32 typed arrays
    assert z_s.shape == np.asarray(feas.data[idx[0]].z).shape
    np.testing.assert_array_equal(np.isfinite(z_q), np.isfinite(z_s))
    if np.isfinite(z_q).any():
        assert np.nanmin(z_q) > 0.5 and np.nanmax(z_q) < 5  # L/min
    fig_q = maps.feasibility_map(study, result, color="qvr_max")
    assert fig_q.layout.updatemenus[1].active == 1
    with pytest.raises(ValueError, match="stroke_margin"):
        maps.feasibility_map(study, color="x_max")


def test_feasibility_map_without_result_and_with_a_design(study):
    from explorer.api import make_design

    des = make_design(study, A_r0="0.1 mm^2", d="1 mm", bender="CMBR08")
    fig = maps.feasibility_map(study, chosen=des)
    star = [t for t in fig.data if t.name == "chosen design"]
    assert star and star[0].x[0] == pytest.approx(0.1) and star[0].y[0] == pytest.approx(1.0)
    assert not [t for t in fig.data if (t.name or "").startswith("top ")]
    assert "chosen design" not in [t.name for t in maps.feasibility_map(study, chosen=False).data]
