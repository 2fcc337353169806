"""Issue 15 in a real headless Chromium: the paper study's report is light (<= 6 MB) and opens
fast (load to first plot drawn, against a blank page opened the same way), and the Pareto plot's
fronts are monotone as drawn (the x and y plotly.js holds for each front line).

Browser set-up: tests/helpers/browser.py; the skip/fail rule: the ``chromium`` fixture of
tests/conftest.py.
"""

from __future__ import annotations

import html
import json
import re
import time
from pathlib import Path

import pytest
from helpers.browser import CHROMIUM_FLAGS, DevToolsBrowser, run_chromium
from helpers.paths import ROOT

#: the issue's targets: report size, and opening time here (a blank page opens in ~0.6 s here)
MAX_REPORT_BYTES = 6_000_000
OPENING_TARGET_S = 3.0
BLANK_HERE_S = 0.6

# Injected first in <head>: collect errors; when the page's loader is done (window.explorerReady),
# report its times and, for the Pareto plot, the x and y of every front line as plotly.js holds them.
PROBE = r"""<script>
window.__probe_errors = [];
window.addEventListener('error', function (e) { window.__probe_errors.push(String(e.message || e)); });
window.addEventListener('load', function () {
  var t_load = performance.now();
  Promise.resolve(window.explorerReady).then(function (n) {
    var fronts = [];
    document.querySelectorAll('.plotly-graph-div').forEach(function (gd) {
      (gd._fullData || []).forEach(function (t) {
        var meta = t.meta || {};
        if (meta.role === 'front') {
          fronts.push({div: gd.id, bender: meta.bender, mode: t.mode,
                       x: Array.prototype.slice.call(t.x), y: Array.prototype.slice.call(t.y)});
        }
      });
    });
    var drawn = Array.prototype.filter.call(document.querySelectorAll('.plotly-graph-div'),
      function (gd) { return gd.querySelectorAll('svg.main-svg').length > 0; }).length;
    var pre = document.createElement('pre');
    pre.id = 'probe-report';
    pre.textContent = JSON.stringify({times: window.explorerTimes || null, load_ms: t_load,
                                      fronts: fronts, drawn: drawn, errors: window.__probe_errors});
    document.body.appendChild(pre);
  }, function (e) {
    var pre = document.createElement('pre');
    pre.id = 'probe-report';
    pre.textContent = JSON.stringify({failed: String(e), errors: window.__probe_errors});
    document.body.appendChild(pre);
  });
});
</script>"""


def _open(chromium, page: Path, workdir: Path) -> tuple[dict, float]:
    """Open a probed copy of ``page``; the probe's report and the wall time of the browser run."""
    text = page.read_text(encoding="utf-8")
    probed = workdir / f"probe-{page.name}"
    probed.write_text(text.replace("<head>", "<head>\n" + PROBE, 1), encoding="utf-8")
    t0 = time.perf_counter()
    proc = run_chromium(chromium, ["--virtual-time-budget=30000", "--dump-dom", probed.as_uri()], workdir)
    wall = time.perf_counter() - t0
    m = re.search(r'<pre id="probe-report">(.*?)</pre>', proc.stdout, re.S)
    assert m, f"the probe did not report (chromium exit {proc.returncode}): {proc.stderr[-2000:]}"
    return json.loads(html.unescape(m.group(1))), wall


#: resolves, in the page, with the navigation-relative time [ms] of its load event
LOADED = (
    "new Promise(function (r) { if (document.readyState === 'complete') "
    "r(performance.getEntriesByType('navigation')[0].loadEventEnd); else addEventListener('load', "
    "function () { setTimeout(function () { r(performance.getEntriesByType('navigation')[0]"
    ".loadEventEnd); }, 0); }); })"
)
#: resolves with the navigation-relative time [ms] of the page's first plot drawn
FIRST_PLOT = "window.explorerFirstPlot"


def _time_to(chromium, page: Path, workdir: Path, expression: str) -> tuple[float, dict]:
    """Seconds from starting the browser to the moment ``expression`` (a promise of a time in ms
    since navigation, evaluated in ``page`` once it has loaded) says, and the page's times."""
    flags = [f for f in CHROMIUM_FLAGS if f != "--headless"] + ["--headless=new"]
    b = DevToolsBrowser(chromium, workdir, flags)
    try:
        b.send("Target.getTargets")  # the browser is up
        b.open(page.as_uri())
        deadline = time.monotonic() + 60
        while not b.evaluate(
            f"location.href === {json.dumps(page.as_uri())} && document.readyState === 'complete'"
        ):
            assert time.monotonic() < deadline, f"{page} did not load"
            time.sleep(0.02)
        value = b.evaluate(
            f"Promise.resolve({expression}).then(function (t) {{ return {{t: t, "
            "now: performance.now(), times: window.explorerTimes || null}; })"
        )
        wall_now = time.perf_counter() - b.t_start
        navigation_start = wall_now - value["now"] / 1e3  # browser start to navigation [s]
        return navigation_start + value["t"] / 1e3, value
    finally:
        b.close()


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory):
    # the paper study's own run, as `explorer run` makes it (its report is what the issue measures)
    from explorer.inputs.study import load_study
    from explorer.pipeline import run_pipeline

    out = tmp_path_factory.mktemp("paper-run")
    # the paper study's report with its top_k confirmed once: the page's weight and speed are
    # what is measured here (the closed loop's own run is tests/cli/test_cmd_run.py's)
    study = load_study(ROOT / "studies" / "paper.toml").replace(search={"enabled": False})
    res = run_pipeline(study, out)
    return out, res


@pytest.mark.slow  # the paper study end to end (tuning, confirmation) once for the module
def test_paper_report_is_light(paper_run):
    """Issue 15 item 8: the paper study's report.html <= 6 MB (12 MB before), plotly.js once."""
    out, _ = paper_run
    page = out / "report.html"
    size = page.stat().st_size
    print(f"report.html: {size / 1e6:.2f} MB")
    assert size <= MAX_REPORT_BYTES
    text = page.read_text(encoding="utf-8")
    assert text.count('id="explorer-plotlyjs"') == 1
    assert "cdn.plot.ly" not in text and "<script src" not in text


@pytest.mark.browser  # headless Chromium
@pytest.mark.slow
def test_paper_report_opens_fast(chromium, paper_run, tmp_path):
    """Issue 15 item 8: opening the paper study's report (browser start to the first plot drawn)
    within 3 s here, measured as a ratio to a blank page opened the same way (browser start to
    its load event): 3 s / 0.6 s, 5x. The best of three openings of each (the machine is shared).
    Measured here: blank 0.41-0.54 s, report to first plot about 2.0 s (plotly.js's evaluation is
    about 1 s of it)."""
    out, _ = paper_run
    blank = tmp_path / "blank.html"
    blank.write_text(
        "<!DOCTYPE html><html><head><meta charset='utf-8'></head><body>blank</body></html>", encoding="utf-8"
    )
    t_blank = min(_time_to(chromium, blank, tmp_path, LOADED)[0] for _ in range(3))
    runs = [_time_to(chromium, out / "report.html", tmp_path, FIRST_PLOT) for _ in range(3)]
    t_report, value = min(runs, key=lambda r: r[0])
    ratio = t_report / t_blank
    print(
        f"blank page {t_blank:.2f} s, report to first plot {t_report:.2f} s = {ratio:.2f}x blank "
        f"(target {OPENING_TARGET_S / BLANK_HERE_S:.1f}x); page times {value['times']}"
    )
    assert ratio <= OPENING_TARGET_S / BLANK_HERE_S


@pytest.mark.browser  # headless Chromium
@pytest.mark.slow
def test_paper_report_draws_every_plot_and_pareto_fronts_are_monotone(chromium, paper_run, tmp_path):
    """Issue 15 items 7 and 8 in the browser: every plot of the paper study's report drawn without
    an error, and each front line of the Pareto plot rises in x and in y as plotly.js draws it."""
    out, _ = paper_run
    rep, _ = _open(chromium, out / "report.html", tmp_path)
    assert rep.get("errors") == [] and "failed" not in rep, rep
    n_div = (out / "report.html").read_text(encoding="utf-8").count('class="plotly-graph-div"')
    assert rep["drawn"] == n_div >= 8
    fronts = rep["fronts"]
    assert fronts, "no front line found in the Pareto plot"
    for f in fronts:
        x, y = f["x"], f["y"]
        assert "lines" in f["mode"]
        assert all(b > a for a, b in zip(x, x[1:])), f"{f['bender']}: stroke margin not monotone {x}"
        assert all(b > a for a, b in zip(y, y[1:])), f"{f['bender']}: qvr_max not monotone {y}"
    assert max(len(f["x"]) for f in fronts) >= 3  # a real front, not single points


@pytest.mark.browser  # headless Chromium
def test_a_figure_from_plotlys_own_to_html_is_packed_and_drawn(chromium, tmp_path):
    """Another section's figure written with plotly's ``to_html`` (an inline script) is packed like
    the page's own and drawn by its loader, in page order, without an error."""
    import plotly.graph_objects as go
    import plotly.io as pio

    from explorer.core.io import write_text_atomic
    from explorer.plots.report_page import render_page

    own = go.Figure(go.Scatter(x=[0, 1, 2], y=[0, 1, 4], name="own"))
    other = go.Figure(go.Scatter(x=list(range(3000)), y=[v % 7 for v in range(3000)], name="other"))
    html_block = pio.to_html(other, include_plotlyjs=False, full_html=False, div_id="other-fig")
    page = tmp_path / "mixed.html"
    text = render_page("mixed", [("own", own), ("other", f'<div class="figure">{html_block}</div>')])
    assert "Plotly.newPlot(" not in text.split('id="explorer-plotlyjs"')[0]  # packed, not inline
    assert text.count('class="explorer-inline"') == 1
    write_text_atomic(page, text)
    rep, _ = _open(chromium, page, tmp_path)
    assert rep.get("errors") == [] and "failed" not in rep, rep
    assert rep["drawn"] == 2
