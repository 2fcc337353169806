"""The report and maps pages (explorer.plots.report_page): one self-contained page, written
atomically; PNG export through kaleido."""

from __future__ import annotations

import json
import re
import sys

import pytest

pytest.importorskip("plotly")

from explorer.plots import maps  # noqa: E402
from explorer.plots import report_page as report  # noqa: E402

# ---- the report ---------------------------------------------------------------------------------


def test_report_is_one_self_contained_page(tmp_path, result):
    import pandas as pd
    import plotly.graph_objects as go

    fig = go.Figure(go.Scatter(x=[0, 1], y=[0, 1]))
    fig.update_layout(title_text="step 1 mm")
    confirmed = result.top.head(2).assign(success=True, rise_time_ms=[4.1, 4.3])
    path = report.write_report(
        tmp_path,
        result,
        confirmed=confirmed,
        transient_figures=[fig],
        extra_tables={"Leakage check": pd.DataFrame({"a": [1.5]})},
    )
    assert path == tmp_path / "report.html"
    text = path.read_text(encoding="utf-8")
    from plotly.offline import get_plotlyjs

    from explorer.plots.page import unpack

    # plotly.js embedded once, packed (gzip + base64), and it is the installed plotly's bundle
    packed = re.findall(
        r'<script type="application/gzip\+base64" id="explorer-plotlyjs">([^<]*)</script>', text
    )
    assert len(packed) == 1 and unpack(packed[0]) == get_plotlyjs()
    assert "<script src" not in text and "cdn.plot.ly" not in text and "https://" not in text
    # every figure is a packed plotly JSON drawn by the loader
    specs = re.findall(r'class="explorer-figure" data-div="[^"]+">([^<]*)</script>', text)
    assert len(specs) == 8 and all("data" in json.loads(unpack(b)) for b in specs)
    assert "Confirmed designs" in text and "rise_time_ms" in text and "Leakage check" in text
    assert "Transient: step 1 mm" in text
    assert text.count('class="plotly-graph-div"') == 8  # 5 maps, feasibility, Pareto, 1 transient
    assert [p.name for p in tmp_path.iterdir()] == ["report.html"]  # atomic: no temporary file left
    for col in ("A_r0_mm2", "qvr_max_lpm", "stroke_margin_um"):
        assert col in text
    s = result.summary()
    assert f"<td>{s['feasible']}</td>" in text


@pytest.mark.slow
def test_report_rewrites_atomically_and_rejects_non_figures(tmp_path, result):
    path = report.write_report(tmp_path, result)
    first = path.stat().st_ino
    path2 = report.write_report(tmp_path, result)
    assert path2 == path and path.stat().st_ino != first  # replaced by a rename, not rewritten
    with pytest.raises(TypeError, match="plotly Figure"):
        report.write_report(tmp_path / "x", result, transient_figures=[("bad", object())])
    assert not (tmp_path / "x" / "report.html").exists()


def test_write_maps(tmp_path, study):
    paths = report.write_maps(study, tmp_path)
    assert paths == [tmp_path / "maps.html"]
    text = paths[0].read_text(encoding="utf-8")
    assert text.count('class="plotly-graph-div"') == 6  # 5 maps and the feasibility map
    assert "<script src" not in text


def test_png_export_needs_kaleido(tmp_path, monkeypatch, study):
    fig = maps.flow_force_map(study)
    monkeypatch.setitem(sys.modules, "kaleido", None)  # as if kaleido were absent
    with pytest.raises(report.KaleidoUnavailable, match="pip install kaleido"):
        report.write_pngs({"flow force": fig}, tmp_path)


@pytest.mark.slow
@pytest.mark.browser  # headless Chromium
def test_png_export_with_kaleido(tmp_path, study):
    pytest.importorskip("kaleido", reason="kaleido is optional: pip install kaleido")
    try:
        paths = report.write_pngs({"flow force": maps.flow_force_map(study)}, tmp_path)
    except report.KaleidoUnavailable as exc:
        pytest.skip(f"kaleido present but cannot export here: {exc}")
    assert paths[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
