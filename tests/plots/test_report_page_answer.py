"""The report's answer first, its wide tables cut to 15 key columns, and the figure fixes: the
band figure's sine panels, the x_max map's key of the dashed lines by d, the star of the maps."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

pytest.importorskip("plotly")

from explorer.plots import band_figures, maps, recommendation_card, report_page  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


def test_a_wide_table_shows_15_key_columns_and_the_rest_collapsed():
    cols = [
        "rank",
        "source",
        "bender",
        "A_r0_mm2",
        "d_mm",
        "x0_mm",
        "confirmed_status",
        "failed_requirements",
    ]
    cols += [f"metric_{i}_at_1mm" for i in range(451)]  # 459 columns, as confirmed.csv
    frame = pd.DataFrame([dict.fromkeys(cols, 1.0) | {"failed_requirements": "x" * 900}])
    text = report_page._table_html(frame)
    main, _, rest = text.partition("<details>")
    assert main.count("<th>") == 15 and "confirmed_status" in main and "failed_requirements" in main
    assert "the other 444 columns" in rest and "metric_450_at_1mm" in rest and "metric_450_at_1mm" not in main
    assert "white-space: nowrap" in report_page._CSS  # a long cell stays one line (<= 200 px a row)
    narrow = report_page._table_html(frame[cols[:10]])
    assert "<details>" not in narrow and narrow.count("<th>") == 10


def test_key_columns_keep_the_tables_order():
    assert report_page.key_columns(["b", "rank", "a", "bender"], limit=3) == ["b", "rank", "bender"]


def _rec(**kw):
    rec = {
        "design": {"bender": "CMBR08", "yield": 0.5, "qvr_max_lpm": 1.2, "confirmed_status": "pass"},
        "meets_min_yield": False,
        "min_yield": 0.99,
        "yield_required": False,
        "warning": "No design of this study meets the yield of 99.0%",
        "sentences": ["Build CMBR08, A_r0 = 0.1 mm², d = 1 mm, x0 = 58 µm.", "The runner-up, X, draws less."],
    }
    rec.update(kw)
    return rec


def test_the_answer_shows_status_design_checks_runner_up_and_trade_off():
    text = recommendation_card.answer_html(_rec())
    assert "no design meets" in text and "Build CMBR08" in text and "The runner-up" in text
    assert "target 99%" in text and "required" not in text
    assert "Trade-off" not in text  # none in the record
    text = recommendation_card.answer_html(
        _rec(status="meets", yield_required=True, trade_offs=[{"text": "0.1 L/min more for 2 µm"}])
    )
    assert "<b>meets</b>" in text and "required 99%" in text and "Trade-off: 0.1 L/min more for 2 µm" in text
    heading, block = recommendation_card.recommendation_block(_rec())
    assert block.index('id="answer"') < block.index("<details>")  # the answer before the reasons


def test_band_figure_titles_a_sine_panel_as_a_sine():
    env = {"t": [0.0, 0.01], "min": [0.0, 1e-4], "max": [0.0, 2e-4], "nominal": [0.0, 1.5e-4]}
    res = SimpleNamespace(envelopes={"0.5mm": env, "50Hz": env, "100Hz": env}, sample=[0, 1])
    fig = band_figures.band_figure(res, title="t")
    titles = [a.text for a in fig.layout.annotations]
    assert titles[:3] == ["0.5mm step", "50Hz sine", "100Hz sine"]


def test_x_max_map_keys_each_dashed_line_by_its_d():
    from explorer.inputs.study import load_study

    study = load_study(ROOT / "studies" / "paper.toml")
    fig = maps.x_max_map(study)
    limits = [t for t in fig.data if (t.meta or {}).get("role") == "limit"]
    key = [t for t in fig.data if (t.meta or {}).get("role") == "limit-key"]
    ds = sorted({t.meta["d_mm"] for t in limits})
    assert sorted(t.meta["d_mm"] for t in key) == ds and len(key) == len(ds) > 1
    for k in key:  # the key's dash is the dash of every bender's line at that d
        assert {t.line.dash for t in limits if t.meta["d_mm"] == k.meta["d_mm"]} == {k.line.dash}
        assert f"{k.meta['d_mm']:.4g}" in k.name or f"{k.meta['d_mm']:g}" in k.name


def test_the_maps_star_is_the_recommended_design_or_the_nominal_best_named_so():
    from explorer.analysis.survey.study_survey import run_study
    from explorer.inputs.study import load_study

    study = load_study(ROOT / "studies" / "paper.toml").replace(
        design_space={
            "A_r0": {"min": "0.05 mm^2", "max": "0.4 mm^2", "n": 8},
            "d": {"min": "0.4 mm", "max": "1.6 mm", "n": 7},
        }
    )
    result = run_study(study)
    fig = maps.feasibility_map(study, result)
    names = {t.name for t in fig.data}
    assert "nominal best of the sweep (rank 1)" in names and "recommended design" not in names
    last = result.ranked.iloc[-1]
    recommended = {"bender": last.bender, "A_r0_mm2": last.A_r0_mm2, "d_mm": last.d_mm}
    fig = maps.feasibility_map(study, result, recommended=recommended)
    star = [t for t in fig.data if t.name == "recommended design"]
    assert star and star[0].x[0] == pytest.approx(last.A_r0_mm2) and star[0].y[0] == pytest.approx(last.d_mm)


def test_explorer_maps_in_a_run_folder_stars_that_runs_recommendation(tmp_path):
    import json

    from explorer.cli.cmd_maps import run_recommendation
    from explorer.inputs.study import load_study

    study = load_study(ROOT / "studies" / "paper.toml")
    design = {"bender": "CMBR08", "A_r0_mm2": 0.145, "d_mm": 0.75}
    (tmp_path / "recommendation.json").write_text(json.dumps({"design": design}), encoding="utf-8")
    (tmp_path / "study.json").write_text(json.dumps({"hash": study.content_hash()}), encoding="utf-8")
    assert run_recommendation(tmp_path, study) == design
    (tmp_path / "study.json").write_text(json.dumps({"hash": "another study"}), encoding="utf-8")
    assert run_recommendation(tmp_path, study) is None  # another study's run: not its star
    assert run_recommendation(tmp_path / "none", study) is None


def test_the_ranked_view_is_the_robust_order_with_the_full_model_status():
    ranked = pd.DataFrame(
        {
            "rank": [1, 2, 3, 4],
            "bender": "CMBR08",
            "qvr_max_lpm": [1.0, 1.1, 1.2, 1.3],
            "robust_rank": [2, np.nan, 1, np.nan],  # the robust stage's order: 3 first, then 1
        }
    )
    result = SimpleNamespace(ranked=ranked)
    confirmed = pd.DataFrame(
        {"rank": [3, -1], "source": ["sweep", "reference"], "confirmed_status": ["pass", "fail"]}
    )
    view = report_page.ranked_view(result, confirmed)
    assert list(view["rank"]) == [3, 1, 2, 4] and list(view["robust_order"].iloc[:2]) == [1, 2]
    assert list(view["full_model"]) == ["pass", "not confirmed", "not confirmed", "not confirmed"]
    assert np.all(pd.isna(view["robust_order"].iloc[2:]))


def test_the_confirmation_legend_sits_above_the_first_panels_title():
    from explorer.plots.confirmation_figures import confirmation_figure_dict

    t = np.linspace(0, 50, 200)
    frame = {"t_ms": t, "X_ref_mm": np.where(t > 5, 0.5, 0.0), "X_mm": np.where(t > 6, 0.5, 0.0)}
    tests = [
        {"label": "0.5mm", "kind": "step", "frame": frame, "step_mm": 0.5, "holds_ms": [(5, 25)]},
        {"label": "50Hz", "kind": "sine", "frame": frame, "analysed_ms": (10, 50)},
    ]
    fig = confirmation_figure_dict(tests, "every test")
    lay = fig["layout"]
    plot_px = lay["height"] - lay["margin"]["t"] - lay["margin"]["b"]
    # the first panel's title: an annotation anchored at its bottom on the top of the plot area
    titles = [a for a in lay.get("annotations", []) if a.get("yanchor") == "bottom"]
    top_title = max(a["y"] for a in titles)
    gap_px = (lay["legend"]["y"] - top_title) * plot_px
    assert lay["legend"]["yanchor"] == "bottom" and gap_px >= 24  # a 14 px title fits below the legend
    # and the legend stays inside the top margin (below the figure's own title)
    assert (lay["legend"]["y"] - 1.0) * plot_px < lay["margin"]["t"] - 60
