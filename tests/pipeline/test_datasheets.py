"""Datasheets through the pipeline (explorer.pipeline.datasheets): the backends give the same
datasheet value for value, and `explorer run` writes the recommended design's datasheet."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from explorer.physics.transient.paper import paper_system
from explorer.pipeline import run_pipeline
from explorer.pipeline.datasheets import write_design_datasheet


def test_serial_and_loky_datasheets_are_identical(tmp_path, coarse_datasheet_study):
    study = coarse_datasheet_study()
    system = paper_system()
    a, _ = write_design_datasheet(study, system, tmp_path / "serial", backend="serial")
    b, _ = write_design_datasheet(study, system, tmp_path / "loky", backend="loky", jobs=2)
    for key in ("tasks", "computed"):
        a.summary.pop(key), b.summary.pop(key)
    assert json.dumps(a.summary, default=str) == json.dumps(b.summary, default=str)
    assert a.frequency_response.equals(b.frequency_response)
    # a second datasheet of the same design comes from the cache
    c, _ = write_design_datasheet(study, system, tmp_path / "serial", backend="serial")
    assert c.summary["computed"] == 0 and c.summary["tasks"] == a.n_simulations


@pytest.mark.slow
def test_run_writes_the_recommended_designs_datasheet(tmp_path, coarse_datasheet_study):
    study = coarse_datasheet_study(top_k=1)
    res = run_pipeline(study, tmp_path / "run", backend="serial", report=False)
    pages = [p for k, p in res.files.items() if k.startswith("datasheet")]
    assert len(pages) == 1 and Path(pages[0]).is_file()
    s = json.loads((Path(pages[0]).parent / "datasheet.json").read_text())
    conf = res.confirmed
    if "recommended" in conf and conf["recommended"].any():
        conf = conf[conf["recommended"]]
    assert s["design"].startswith(f"rank {int(conf['rank'].iloc[0])}:")
