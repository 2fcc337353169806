"""The HTML pages open in a real headless Chromium: no JavaScript error, every plot drawn (its
container holds SVG with traces), the feasibility map's dropdown and colour buttons work, and the
page works offline (every host name resolves to nothing, so a CDN could not be reached).

Needs Debian's ``chromium`` (``apt-get install -y chromium``); set ``EXPLORER_CHROMIUM`` to use
another binary. Without a browser these tests skip, except under CI (``CI`` set), where they fail.
Screenshots go to a temporary directory (``EXPLORER_SCREENSHOT_DIR`` to keep them). Browser
set-up: ``tests/helpers/browser.py``; the ``chromium`` and ``shots`` fixtures: ``tests/conftest.py``."""

from __future__ import annotations

import pytest
from helpers.browser import INSTALL_HINT, assert_all_drawn, find_chromium, in_ci, probe_page, screenshot
from helpers.paths import ROOT

# ---- pages under test ------------------------------------------------------------------------


@pytest.fixture(scope="module")
def pages(tmp_path_factory):
    import plotly.graph_objects as go

    from explorer.api import run_study
    from explorer.inputs.study import load_study
    from explorer.plots.report_page import write_maps, write_report

    out = tmp_path_factory.mktemp("pages")
    study = load_study(ROOT / "studies" / "paper.toml")
    result = run_study(study)
    # a stand-in transient figure (the full model's plots come from explorer.plots.time_histories)
    t = [i * 1e-3 for i in range(200)]
    transient = go.Figure(go.Scatter(x=t, y=[min(1.0, x / 0.02) for x in t], name="X"))
    transient.update_layout(title_text="step response")
    report = write_report(out / "run", result, confirmed=result.top.head(3), transient_figures=[transient])
    maps = write_maps(study, out / "maps", result)
    return {"study": study, "result": result, "report": report, "maps": maps[0], "dir": out}


@pytest.mark.slow
@pytest.mark.browser  # headless Chromium
def test_report_opens_without_errors_and_draws_every_plot(chromium, pages, shots):
    rep = probe_page(chromium, pages["report"], pages["dir"])
    # 5 paper maps, feasibility map, Pareto plot, 1 transient figure
    assert_all_drawn(rep, 8)
    shot = screenshot(chromium, pages["report"], shots / "report.png", pages["dir"])
    assert shot.exists()


@pytest.mark.slow
@pytest.mark.browser  # headless Chromium
def test_maps_page_draws_and_feasibility_dropdown_switches_views(chromium, pages, shots):
    rep = probe_page(chromium, pages["maps"], pages["dir"])
    assert_all_drawn(rep, 7)  # 5 paper maps, feasibility map, Pareto plot
    feas = [p for p in rep["plots"] if p["menus"] == 2]
    assert len(feas) == 1, "exactly one plot (the feasibility map) has the two menus"
    fid = feas[0]["id"]
    assert feas[0]["heatmap_images"] >= 1, "the feasibility heatmaps did not draw"
    presses = [m for m in rep["menus"] if m["id"] == fid and m["menu"] == 0]
    n_views = len(pages["study"].benders) * 2
    assert len(presses) == n_views
    # each view (bender x x0 rule) shows a different set of traces, and draws heatmaps
    assert len({tuple(m["visible"]) for m in presses}) == n_views
    assert all(m["heatmap_images"] >= 1 for m in presses)
    colour = [m for m in rep["menus"] if m["id"] == fid and m["menu"] == 1]
    assert [m["ok"] for m in colour] == [True, True]
    screenshot(chromium, pages["maps"], shots / "maps.png", pages["dir"])


@pytest.mark.browser  # headless Chromium
def test_feasibility_map_alone_screenshot(chromium, pages, shots):
    """A page holding the feasibility map only, for a screenshot a reviewer can look at."""
    from explorer.cli import write_text_atomic
    from explorer.plots.maps import feasibility_map
    from explorer.plots.report_page import render_page

    page = pages["dir"] / "feasibility.html"
    write_text_atomic(
        page,
        render_page("feasibility", [("Feasibility map", feasibility_map(pages["study"], pages["result"]))]),
    )
    rep = probe_page(chromium, page, pages["dir"])
    assert_all_drawn(rep, 1)
    screenshot(chromium, page, shots / "feasibility.png", pages["dir"], size=(1300, 900))


@pytest.mark.browser  # headless Chromium
def test_probe_catches_errors_and_a_page_that_needs_the_network(chromium, tmp_path):
    """The checks can fail: a script error is reported, and a page loading plotly.js from a CDN
    does not get it (offline), so it draws nothing."""
    page = tmp_path / "bad.html"
    page.write_text(
        "<!DOCTYPE html><html><head><meta charset='utf-8'>"
        "<script src='https://cdn.plot.ly/plotly-2.35.2.min.js'></script></head><body>"
        "<div id='p' class='plotly-graph-div'></div>"
        "<script>Plotly.newPlot('p', [{y: [1, 2]}]);</script></body></html>",
        encoding="utf-8",
    )
    rep = probe_page(chromium, page, tmp_path)
    assert rep["plotly"] == "undefined"
    assert any("Plotly" in e for e in rep["errors"]), rep["errors"]
    assert rep["plots"][0]["svg"] == 0
    with pytest.raises(AssertionError):
        assert_all_drawn(rep, 1)


def test_missing_browser_skips_locally_and_fails_in_ci(monkeypatch, tmp_path):
    """The skip/fail rule itself, without a browser: CI set -> failure, unset -> skip."""
    monkeypatch.setenv("EXPLORER_CHROMIUM", str(tmp_path / "no-such-chromium"))
    assert find_chromium() is None
    monkeypatch.setenv("CI", "true")
    assert in_ci()
    monkeypatch.setenv("CI", "")
    assert not in_ci()
    monkeypatch.setenv("CI", "false")
    assert not in_ci()
    assert "apt-get install -y chromium" in INSTALL_HINT
