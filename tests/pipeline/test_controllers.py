"""Tuning and bands in the pipeline (explorer.pipeline.controllers)."""

import math

import pandas as pd
import pytest
from helpers.study_files import SMALL_AUTO

import explorer


@pytest.mark.slow
def test_pipeline_tunes_each_design_and_reports_its_bands(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(SMALL_AUTO)
    study = explorer.load_study(p)
    first = explorer.run_pipeline(study, tmp_path / "out", backend="serial", report=False)
    row = first.confirmed.iloc[0]
    assert row["tuning"] == "auto" and 0 < row["tuning_simulations"] <= 20
    assert row["tuning_margin_met"] in (True, False)
    # the confirmation ran the tuned controller: its gains are in the task's system and key
    tuned = [t for t in first.tasks if t.rank == row["rank"]][0].system.controller
    assert tuned.K_p * 1e-3 == row["K_p_V_per_mm"] and tuned.anti_windup == row["anti_windup"]
    lo, nom, hi = (
        row["rise_time_ms_at_0.5mm_min"],
        row["rise_time_ms_at_0.5mm"],
        row["rise_time_ms_at_0.5mm_max"],
    )
    assert lo <= nom <= hi
    assert row["robust_status"] in ("pass", "fail")
    if row["robust_status"] == "fail":  # robust = true: the band decides
        assert row["confirmed_status"] != "pass"
    table = pd.read_csv(tmp_path / "out" / "bands.csv")
    assert set(table.columns) >= {"rank", "test", "metric", "nominal", "min", "max", "driver"}
    again = explorer.run_pipeline(study, tmp_path / "out", backend="serial", report=False)
    assert again.computed == 0  # tuning and bands read back from the cache
    assert again.confirmed.iloc[0]["K_p_V_per_mm"] == row["K_p_V_per_mm"]


def test_band_columns_join_without_a_pandas_warning():
    """Two hundred band columns on a wide confirmed table: joined at once, so that pandas never
    warns of a fragmented frame (a raw warning that reached the user's console), and an existing
    column keeps its place with the band's value."""
    import warnings

    import pandas as pd

    from explorer.analysis.control.bands import Band, BandResult
    from explorer.pipeline.controllers import BAND_METRICS, add_band_columns

    metric = next(iter(BAND_METRICS))
    tests = [f"{t}mm" for t in range(100)]
    bands = [Band(t, metric, 1.0, 0.5, 1.5, "N", 0.1) for t in tests]
    br = BandResult(bands, ("N",), [{}] * 16, {}, 0, 16)
    wide = {f"c{i}": [0.0, 0.0] for i in range(120)}
    confirmed = pd.DataFrame({"rank": [3, 7], f"{metric}_at_0mm_min": [9.0, 9.0], **wide})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = add_band_columns(confirmed, {3: br})
    assert list(out.columns[: confirmed.shape[1]]) == list(confirmed.columns)
    assert out[f"{metric}_at_0mm_min"].tolist()[0] == 0.5
    assert math.isnan(out[f"{metric}_at_0mm_min"].tolist()[1])
    assert out[f"{metric}_at_99mm_max"].tolist()[0] == 1.5
    assert out["band_samples"].tolist()[0] == 16
