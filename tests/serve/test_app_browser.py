"""``explorer serve`` in headless Chromium (Debian's, driven by Playwright): open the page, move
the d slider and see the stroke margin ``explorer evaluate`` gives, push the design out of the
feasible region and see the violated constraint named, press Simulate and see the step
response (a second press from the cache within 2 s), pin it, start a run of a small study and
see its recommendation. The panel's redraw after a change is timed in the page (at most
100 ms). The last screenshot is the docs' figure (docs/figures/serve.png).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import statistics
import sys
import time
from pathlib import Path

import pytest
from helpers.server import CHROMIUM_ARGS, PAPER, ROOT, SMALL_STUDY, Server

# timed: a redraw and a cached Simulate against wall-clock bounds (scaled by the load average,
# which lags a neighbour test's burst)
pytestmark = [pytest.mark.browser, pytest.mark.slow, pytest.mark.timed]

CHROMIUM = os.environ.get("EXPLORER_CHROMIUM") or shutil.which("chromium") or "/usr/bin/chromium"
FIGURE = ROOT / "docs" / "figures" / "serve.png"


#: the most a change of the panel may take to its redrawn numbers and map [ms] (on an idle machine)
REDRAW_MS = 100.0
#: the most a design simulated before may take to its drawn responses [s] (on an idle machine)
CACHED_S = 2.0


def _load_factor() -> float:
    """How many times over the machine's cores are asked for (1 when idle): the 2 cores here are
    shared, and a redraw timed while eight test suites run is the machine's time, not the page's."""
    try:
        return max(1.0, os.getloadavg()[0] / (os.cpu_count() or 1))
    except OSError:
        return 1.0


def _need_browser():
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        if os.environ.get("CI"):
            raise
        pytest.skip('playwright not installed: pip install ".[test]"')
    if not Path(CHROMIUM).exists():
        if os.environ.get("CI"):
            pytest.fail("no chromium: apt-get install -y chromium")
        pytest.skip("no chromium: apt-get install -y chromium")


def _cli_evaluate(capsys, d_mm: float) -> dict:
    from explorer.cli.commands import main

    capsys.readouterr()
    argv = ["evaluate", PAPER, "--Ar0", "0.1 mm^2", "--d", f"{d_mm!r} mm", "--bender", "CMBR08", "--json"]
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    _need_browser()
    s = Server(PAPER, workspace=tmp_path_factory.mktemp("serve") / "ws")
    yield s
    s.stop()


# the later of: the stroke margin's text changed, and the map's point was redrawn (the marker's
# path moved in place, or plotly drew the map again: plotly_afterplot)
_ARM = """() => {
  const el = document.querySelector('#out-stroke_margin_um');
  const gd = document.querySelector('#map .js-plotly-plot');
  const path = gd.querySelector('.shapelayer path[data-index="0"]');
  window.__t = {start: null, text: null, plot: null, before: el.textContent};
  const plotted = () => { if (window.__t.plot === null) window.__t.plot = performance.now(); };
  new MutationObserver(() => { if (window.__t.text === null) window.__t.text = performance.now(); })
    .observe(el, {childList: true, characterData: true, subtree: true});
  if (path) new MutationObserver(plotted).observe(path, {attributes: true, attributeFilter: ['d']});
  gd.once ? gd.once('plotly_afterplot', plotted) : gd.on('plotly_afterplot', plotted);
  document.querySelector('#d-field').addEventListener('keydown', (e) => {
    if (e.key === 'Enter' && window.__t.start === null) window.__t.start = performance.now(); }, {capture: true, once: true});
}"""

# the marker where plotly itself draws it: its path, then plotly's after a relayout to the same place
_MARKER_AS_PLOTLY_DRAWS_IT = """async () => {
  const gd = document.querySelector('#map .js-plotly-plot');
  const d = () => gd.querySelector('.shapelayer path[data-index="0"]').getAttribute('d');
  const ours = d();
  const s = gd.layout.shapes[0];
  await window.Plotly.relayout(gd, {'shapes[0].xanchor': s.xanchor, 'shapes[0].yanchor': s.yanchor});
  return [ours, d()];
}"""


def _set_field(page, field: str, value: str) -> None:
    page.fill(f"#{field}-field", value)
    page.press(f"#{field}-field", "Enter")


def test_the_page_through_every_step(server, capsys):
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        try:
            page = browser.new_page(viewport={"width": 1400, "height": 1000})
            errors = []
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(server.url)
            margin = page.locator("#out-stroke_margin_um")
            page.wait_for_function("(document.querySelector('#out-stroke_margin_um') || {}).textContent > ''")
            first = margin.inner_text()
            assert float(first) == pytest.approx(_cli_evaluate(capsys, 1.0)["stroke_margin_um"], rel=1e-3)

            # move the d slider (a click on its track): the stroke margin follows, to evaluate's value
            track = page.locator("#d-slider").bounding_box()
            page.mouse.click(track["x"] + 0.62 * track["width"], track["y"] + track["height"] / 2)
            page.wait_for_function(
                f"document.querySelector('#out-stroke_margin_um').textContent !== '{first}'"
            )
            d_mm = float(page.input_value("#d-field"))
            assert d_mm != pytest.approx(1.0)
            want = _cli_evaluate(capsys, d_mm)["stroke_margin_um"]
            assert float(margin.inner_text()) == pytest.approx(want, rel=2e-3, abs=2e-3)

            # the redraw after a change, timed in the page: median of five changes <= 100 ms
            took = []
            for i, d in enumerate((0.9, 1.05, 0.95, 1.1, 0.85, 1.0)):
                # the map's plot may be mid-redraw after the last change: arm once it is in the page
                page.wait_for_function("document.querySelector('#map .js-plotly-plot') !== null")
                page.evaluate(_ARM)
                _set_field(page, "d", f"{d}")
                page.wait_for_function(
                    "window.__t.text !== null && window.__t.plot !== null && window.__t.start !== null"
                )
                t = page.evaluate("window.__t")
                if i:  # the first change warms the page's code paths
                    took.append(max(t["text"], t["plot"]) - t["start"])
                want = _cli_evaluate(capsys, d)["stroke_margin_um"]
                assert float(margin.inner_text()) == pytest.approx(want, rel=2e-3, abs=2e-3)
            # the marker moved in place sits where plotly draws it, at the design's d
            ours, plotlys = page.evaluate(_MARKER_AS_PLOTLY_DRAWS_IT)
            nums = [[float(v) for v in re.findall(r"-?[0-9.]+", p)] for p in (ours, plotlys)]
            assert nums[0] == pytest.approx(nums[1], abs=0.05), (ours, plotlys)
            budget = REDRAW_MS * _load_factor()
            med = statistics.median(took)
            print(
                f"panel redraw after a change: median {med:.0f} ms (budget {budget:.0f} ms)",
                file=sys.__stderr__,
            )
            assert med <= budget, took

            # out of the feasible region: the violated constraint named in words
            _set_field(page, "d", "0.45")
            page.wait_for_function("document.querySelector('#violated').textContent.startsWith('Violated')")
            text = page.inner_text("#violated")
            rec = _cli_evaluate(capsys, 0.45)
            assert rec["violated"] and not rec["feasible"]
            from explorer.physics.constraints import CONSTRAINT_MEANING

            for name in rec["violated"]:  # each constraint evaluate names, in words
                assert CONSTRAINT_MEANING[name] in text
            # a bad value: a message in the page, the panel as it was
            _set_field(page, "d", "abc")
            page.wait_for_function(
                "document.querySelector('#panel-error').textContent.includes('not a number')"
            )
            _set_field(page, "d", "1")
            page.wait_for_function("document.querySelector('#panel-error').textContent === ''")

            # Simulate: the step response drawn; a second press answers from the cache within 2 s
            page.click("#simulate")
            # a design not simulated before shows its progress, run by run
            page.wait_for_function(
                "/simulating .* of 6 runs done/.test(document.querySelector('#sim-status').textContent)",
                timeout=120_000,
            )
            page.wait_for_function(
                "document.querySelector('#sim-status').textContent.startsWith('done')", timeout=240_000
            )
            n_traces = page.evaluate("document.querySelector('#response .js-plotly-plot').data.length")
            assert n_traces >= 2
            assert "0.3mm" in page.inner_text("#sim-tests")
            page.click("#pin")
            page.wait_for_function("document.querySelector('#pinned-table').textContent.includes('CMBR08')")
            t0 = time.monotonic()
            page.click("#simulate")
            page.wait_for_function("document.querySelector('#sim-status').textContent.startsWith('running')")
            page.wait_for_function("document.querySelector('#sim-status').textContent.startsWith('done')")
            again = time.monotonic() - t0
            status = page.inner_text("#sim-status")
            print(f"a design simulated before: {again:.2f} s ({status})", file=sys.__stderr__)
            assert "(6 from the cache)" in status  # the paper's six tests, none run again
            assert again <= CACHED_S * _load_factor()

            # a run of a small study as a background job: its recommendation in the page
            page.fill("#study-text", SMALL_STUDY)
            page.click("#run")
            page.wait_for_selector(".job-done .recommendation", timeout=300_000)
            card = page.inner_text(".job-done .recommendation")
            # the answer first: the search's sentence ("<design> meets every requirement ..." or
            # "No design meets ..."), or "Build <design>" for a run that did not search
            assert "CMBR0" in card and ("Build CMBR0" in card or "meets" in card or "Nearest: CMBR0" in card)
            assert page.locator(".job-done a", has_text="report.html").count() == 1
            page.locator("#run").scroll_into_view_if_needed()
            FIGURE.parent.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=str(FIGURE), full_page=True)
            assert not errors, errors
        finally:
            browser.close()
