"""The run's report in a real headless Chromium (Debian's /usr/bin/chromium): the first screen
holds the answer (the recommendation and its status) and is drawn within 3 s; the ranked table's
first row is the robust ranking's first; no table row is taller than 200 px; every figure is
drawn once scrolled to (lazy rendering by section).

The browser is driven over ``--remote-debugging-pipe`` (the DevTools protocol on file
descriptors 3 and 4, NUL-separated JSON), in real time. Without a browser the test skips, except
under CI (``CI`` set), where it fails.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import time
from pathlib import Path

import pytest
from helpers.browser import DevToolsBrowser

ROOT = Path(__file__).resolve().parents[2]
FIRST_SCREEN_S = 3.0
MAX_ROW_PX = 200
VIEW = (1280, 900)

FLAGS = [
    "--headless=new",
    "--no-sandbox",
    "--disable-gpu",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-dev-shm-usage",
    "--hide-scrollbars",
    "--mute-audio",
    f"--window-size={VIEW[0]},{VIEW[1]}",
    "--host-resolver-rules=MAP * ~NOTFOUND",  # offline: nothing can be fetched
]


def _chromium() -> str:
    for name in (os.environ.get("EXPLORER_CHROMIUM"), "/usr/bin/chromium", "chromium", "chromium-browser"):
        if name and (shutil.which(name) or Path(name).is_file()):
            return shutil.which(name) or name
    if os.environ.get("CI"):
        pytest.fail("headless Chromium not found (apt-get install -y chromium)")
    pytest.skip("headless Chromium not found (apt-get install -y chromium)")


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    """The paper's study on a coarse grid with three confirmed designs: the same report, faster."""
    from explorer.inputs.study import load_study
    from explorer.pipeline import run_pipeline

    text = (ROOT / "studies" / "paper.toml").read_text(encoding="utf-8")
    text = re.sub(r"(?m)^A_r0 = \{[^}]*\}", 'A_r0 = { min = "0.05 mm^2", max = "0.4 mm^2", n = 15 }', text)
    text = re.sub(r"(?m)^d = \{[^}]*\}", 'd = { min = "0.4 mm", max = "1.6 mm", n = 13 }', text)
    text = re.sub(r"(?m)^top_k = \d+", "top_k = 3", text)
    text = re.sub(r"(?m)^budget = \d+", "budget = 600", text)  # a short search: the page is the point
    out = tmp_path_factory.mktemp("report-run")
    path = out / "study.toml"
    path.write_text(text, encoding="utf-8")
    res = run_pipeline(load_study(path), out / "o")
    return out / "o", res


@pytest.mark.slow
@pytest.mark.browser
@pytest.mark.timed  # the first screen within FIRST_SCREEN_S, a wall-clock bound
def test_report_answer_first_tables_and_lazy_figures(small_run, tmp_path):
    out, res = small_run
    page = out / "report.html"
    n_div = page.read_text(encoding="utf-8").count('class="plotly-graph-div"')
    assert n_div >= 8
    b = DevToolsBrowser(_chromium(), tmp_path, FLAGS, view=VIEW)
    try:
        b.send("Target.getTargets")
        b.open(page.as_uri())
        deadline = time.monotonic() + 60
        while not b.evaluate(
            f"location.href === {json.dumps(page.as_uri())} && document.readyState !== 'loading'"
        ):
            assert time.monotonic() < deadline, "the report did not load"
            time.sleep(0.02)
        # the first screen: the answer, with its status, inside the viewport, drawn within 3 s
        first = b.evaluate(
            "Promise.resolve(window.explorerFirstScreen).then(function (t) {"
            " var s = document.getElementById('answer-status'), a = document.getElementById('answer');"
            " var build = a ? a.querySelector('.build') : null;"
            " return {t: t, h: innerHeight, status: s ? s.textContent : null,"
            "  status_bottom: s ? s.getBoundingClientRect().bottom : null,"
            "  build: build ? build.textContent : null, build_bottom: build ? build.getBoundingClientRect().bottom : null,"
            "  fcp: (performance.getEntriesByName('first-contentful-paint')[0] || {}).startTime}; })"
        )
        print("first screen:", first)
        rec = res.recommendation
        assert first["status"] in ("meets", "no design meets", rec.get("status"))
        assert first["status"] == ("meets" if rec["meets_min_yield"] else "no design meets") or rec.get(
            "status"
        )
        assert 0 < first["status_bottom"] <= first["h"] and 0 < first["build_bottom"] <= first["h"]
        # the answer first: the search's sentence when the run searched ("No design meets ..." or
        # "<design> meets every requirement ..."), else the recommendation's first sentence
        said = rec.get("answer") or rec["sentences"][0]
        assert first["build"].startswith(said[:40]) and rec["design"]["bender"] in first["build"]
        assert first["t"] / 1e3 <= FIRST_SCREEN_S, first
        # the ranked table's first row: the robust ranking's first design
        ranked = b.evaluate(
            "(function () { var h = Array.prototype.find.call(document.querySelectorAll('h2'),"
            " function (e) { return e.textContent.indexOf('Ranked designs') === 0; });"
            " var t = h.parentNode.querySelector('table.data');"
            " var head = Array.prototype.map.call(t.querySelectorAll('thead th'), function (c) { return c.textContent; });"
            " var row = Array.prototype.map.call(t.querySelector('tbody tr').querySelectorAll('td'), function (c) { return c.textContent; });"
            " return {title: h.textContent, head: head, row: row}; })()"
        )
        robust = res.robust.result.ranking.table
        row = dict(zip(ranked["head"], ranked["row"]))
        assert "robust ranking" in ranked["title"]
        assert int(row["rank"]) == int(robust["rank"].iloc[0]) and int(row["robust_order"]) == 1
        assert "full_model" in row and len(ranked["head"]) <= 15
        # no table row taller than its content: at most 200 px, every table of the page
        heights = b.evaluate(
            "Array.prototype.map.call(document.querySelectorAll('table tr'), function (r) {"
            " return r.getBoundingClientRect().height; })"
        )
        print(f"{len(heights)} rows, tallest {max(heights):.0f} px")
        assert heights and max(heights) <= MAX_ROW_PX
        # lazy rendering: the last figure, scrolled to at once, is drawn before the page is done
        last = b.evaluate(
            "(async function () { var d = document.querySelectorAll('.plotly-graph-div');"
            " var gd = d[d.length - 1]; gd.scrollIntoView(); var t0 = performance.now();"
            " while (!gd.querySelector('svg.main-svg')) { await new Promise(function (r) { setTimeout(r, 50); });"
            "  if (performance.now() - t0 > 60000) break; }"
            " return {s: (performance.now() - t0) / 1e3, drawn: !!gd.querySelector('svg.main-svg'),"
            "  before: document.querySelectorAll('.plotly-graph-div svg.main-svg').length}; })()",
            timeout=90,
        )
        print("last figure after scrolling to it:", last)
        assert last["drawn"]
        # every figure drawn when scrolled to
        drawn = b.evaluate(
            "(async function () { var d = document.querySelectorAll('.plotly-graph-div'), n = 0;"
            " for (var i = 0; i < d.length; i++) { d[i].scrollIntoView(); var t0 = performance.now();"
            "  while (!d[i].querySelector('svg.main-svg') && performance.now() - t0 < 60000)"
            "   await new Promise(function (r) { setTimeout(r, 50); });"
            "  if (d[i].querySelector('svg.main-svg')) n++; }"
            " return {n: n, times: window.explorerTimes}; })()",
            timeout=600,
        )
        print("drawn", drawn["n"], "of", n_div, "order", drawn["times"].get("order"))
        assert drawn["n"] == n_div
        errors = b.evaluate("window.__errors || []")
        assert errors == []
    finally:
        b.close()
