"""Tuning and bands in the pipeline (explorer.pipeline.controllers)."""

import pandas as pd
import pytest

import explorer

SMALL_AUTO = """
[study]
name = "small_auto"
[design_space]
A_r0 = { min = "0.08 mm^2", max = "0.2 mm^2", n = 7 }
d = { min = "0.8 mm", max = "1.2 mm", n = 5 }
benders = ["CMBR08"]
[ranking]
top_k = 1
[tests]
steps = ["0.5 mm"]
sines = []
step_repeats = 1
[tuning]
max_simulations = 20
scan = 8
[unknowns]
samples = 2
robust = true
"""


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
