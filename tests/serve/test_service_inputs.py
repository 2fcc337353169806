"""The design panel's study inputs and a results directory opened read-only: a main-stage or
operating-point value typed in the page changes the study as the same value in the study file
does; a bad one is a one-line message; a results directory answers but runs nothing."""

from __future__ import annotations

import re

import pytest
from helpers.server import PAPER, ROOT, SMALL_STUDY

pytest.importorskip("dash")


def test_a_supply_pressure_typed_in_the_page_is_the_study_files(tmp_path):
    import explorer
    from explorer.serve.service import StudySource

    src = StudySource(PAPER)
    assert src.value("operating_point", "supply_pressure", "bar") == "210 bar"
    edited = src.with_inputs({("operating_point", "supply_pressure"): "150 bar"})
    text = (ROOT / "studies" / "paper.toml").read_text(encoding="utf-8")
    text, n = re.subn(r"(?m)^supply_pressure = .*$", 'supply_pressure = "150 bar"', text)
    assert n == 1
    (tmp_path / "p150.toml").write_text(text, encoding="utf-8")
    by_file = explorer.load_study(tmp_path / "p150.toml")
    kw = {"A_r0": "0.1 mm^2", "d": "1 mm", "bender": "CMBR08"}
    assert explorer.evaluate(edited, **kw) == explorer.evaluate(by_file, **kw)
    assert explorer.evaluate(edited, **kw) != explorer.evaluate(src.study, **kw)
    assert src.with_inputs({("operating_point", "supply_pressure"): "210 bar"}) is src.study


@pytest.mark.parametrize("value", ["abc bar", "150 mm", "-5 bar", "nan bar", "1" * 200])
def test_a_bad_study_input_is_one_line(value):
    from explorer.core.errors import ExplorerError
    from explorer.serve.service import StudySource

    src = StudySource(PAPER)
    with pytest.raises(ExplorerError) as exc:
        src.with_inputs({("operating_point", "supply_pressure"): value})
    assert "\n" not in str(exc.value) and str(exc.value)


def test_a_study_with_a_syntax_error_is_one_line():
    from explorer.core.errors import StudyError
    from explorer.serve.service import study_from_text

    with pytest.raises(StudyError, match="not valid TOML") as exc:
        study_from_text("[study\nname = 1", "the page's study")
    assert "\n" not in str(exc.value)


@pytest.mark.slow
def test_a_results_directory_opens_read_only(tmp_path):
    import explorer
    from explorer.serve import make_service
    from explorer.serve.app import create_app

    (tmp_path / "small.toml").write_text(SMALL_STUDY, encoding="utf-8")
    out = tmp_path / "results"
    explorer.run_pipeline(explorer.load_study(tmp_path / "small.toml"), out, progress=False)
    service = make_service(out, tmp_path / "ws")
    try:
        client = create_app(service).server.test_client()
        r = client.post("/api/runs", json={"study": SMALL_STUDY})
        assert r.status_code == 409 and "read-only" in r.get_json()["error"]
        runs = client.get("/api/runs").get_json()
        assert [j["status"] for j in runs] == ["done"]
        files = runs[0]["files"]
        assert "report.html" in files and "recommendation.json" in files
        assert client.get(files["report.html"]).status_code == 200
        assert client.get("/runs/results/../../etc/passwd").status_code == 404
        r = client.get("/api/evaluate", query_string={"A_r0": "0.15", "d": "1", "bender": "CMBR08"})
        assert r.status_code == 200 and r.get_json()["A_r0_mm2"] == pytest.approx(0.15)
    finally:
        service.jobs.shutdown()
