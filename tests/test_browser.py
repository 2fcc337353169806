"""The HTML pages open in a real headless Chromium: no JavaScript error, every plot drawn (its
container holds SVG with traces), the feasibility map's dropdown and colour buttons work, and the
page works offline (every host name resolves to nothing, so a CDN could not be reached).

Needs Debian's ``chromium`` (``apt-get install -y chromium``); set ``EXPLORER_CHROMIUM`` to use
another binary. Without a browser these tests skip, except under CI (``CI`` set), where they fail.
Screenshots go to a temporary directory (``EXPLORER_SCREENSHOT_DIR`` to keep them).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable", "chrome")
INSTALL_HINT = (
    "headless Chromium not found: install it with `apt-get install -y chromium` "
    "(Debian/Ubuntu) or point EXPLORER_CHROMIUM at a Chrome/Chromium binary"
)

CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-dev-shm-usage",
    "--hide-scrollbars",
    "--mute-audio",
    # offline: no host name resolves, so a page needing a CDN could not draw
    "--host-resolver-rules=MAP * ~NOTFOUND",
]

#: virtual time given to a page's scripts [ms]; chromium returns as soon as the page is idle
VIRTUAL_TIME_MS = 20000
TIMEOUT_S = 60

# Injected first in <head> of a copy of the page: record every error, then after load draw-check
# each plot, press every updatemenu button through plotly's own methods, and write a JSON report
# into the DOM for --dump-dom.
PROBE = r"""<script>
window.__probe_errors = [];
window.addEventListener('error', function (e) {
  window.__probe_errors.push('error: ' + (e.message || String(e)));
});
window.addEventListener('unhandledrejection', function (e) {
  window.__probe_errors.push('unhandled rejection: ' + String(e.reason));
});
(function () {
  var orig = console.error;
  console.error = function () {
    window.__probe_errors.push('console.error: ' + Array.prototype.join.call(arguments, ' '));
    return orig.apply(console, arguments);
  };
})();
function __probe_plot(gd) {
  return {
    id: gd.id,
    svg: gd.querySelectorAll('svg.main-svg').length,
    traces: (gd.data || []).length,
    drawn: gd.querySelectorAll('g.trace, g.hm, g.heatmaplayer image').length,
    heatmap_images: gd.querySelectorAll('g.hm image').length,
    lines: gd.querySelectorAll('path.js-line').length,
    points: gd.querySelectorAll('path.point').length,
    menus: ((gd.layout || {}).updatemenus || []).length,
    visible: (gd.data || []).map(function (t) { return t.visible !== false; })
  };
}
window.addEventListener('load', function () {
  // a page of explorer.plots.page draws after load: wait for its loader (window.explorerReady)
  Promise.resolve(window.explorerReady).catch(function (e) {
    window.__probe_errors.push('loader: ' + String(e));
  }).then(function () { setTimeout(function () {
    var plots = Array.prototype.slice.call(document.querySelectorAll('.plotly-graph-div'));
    var report = {plotly: typeof window.Plotly, plots: plots.map(__probe_plot), menus: []};
    var chain = Promise.resolve();
    plots.forEach(function (gd) {
      ((gd.layout || {}).updatemenus || []).forEach(function (menu, m) {
        (menu.buttons || []).forEach(function (b, i) {
          chain = chain.then(function () {
            return Plotly[b.method].apply(null, [gd].concat(b.args || []));
          }).then(function () {
            var hm = gd.querySelectorAll('g.hm image').length;
            var vis = (gd.data || []).map(function (t) { return t.visible !== false; });
            report.menus.push({id: gd.id, menu: m, button: i, label: b.label, visible: vis,
                               heatmap_images: hm, ok: true});
          }, function (err) {
            report.menus.push({id: gd.id, menu: m, button: i, label: b.label, ok: false,
                               error: String(err)});
          });
        });
      });
    });
    chain.then(function () {
      report.errors = window.__probe_errors;
      var pre = document.createElement('pre');
      pre.id = 'probe-report';
      pre.textContent = JSON.stringify(report);
      document.body.appendChild(pre);
    });
  }, 200); });
});
</script>"""


def find_chromium() -> str | None:
    env = os.environ.get("EXPLORER_CHROMIUM")
    if env:
        return env if Path(env).exists() or shutil.which(env) else None
    for name in CHROMIUM_NAMES:
        path = shutil.which(name)
        if path:
            return path
    return None


def _in_ci() -> bool:
    return os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no")


@pytest.fixture(scope="module")
def chromium():
    path = find_chromium()
    if path is None:
        if _in_ci():
            pytest.fail(f"CI is set but {INSTALL_HINT}")
        pytest.skip(INSTALL_HINT)
    return path


@pytest.fixture(scope="module")
def shots():
    keep = os.environ.get("EXPLORER_SCREENSHOT_DIR")
    if keep:
        Path(keep).mkdir(parents=True, exist_ok=True)
        yield Path(keep)
    else:
        with tempfile.TemporaryDirectory(prefix="explorer-shots-") as d:
            yield Path(d)


def run_chromium(chromium: str, args: list, workdir: Path) -> subprocess.CompletedProcess:
    profile = Path(tempfile.mkdtemp(prefix="profile-", dir=workdir))  # a new, empty profile
    cmd = [chromium, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", *args]
    try:
        return subprocess.run(
            cmd, capture_output=True, text=True, timeout=TIMEOUT_S, stdin=subprocess.DEVNULL
        )
    finally:
        shutil.rmtree(profile, ignore_errors=True)


def probe_page(chromium: str, page: Path, workdir: Path) -> dict:
    """Open a copy of ``page`` with the probe injected; return the probe's JSON report."""
    text = page.read_text(encoding="utf-8")
    assert text.count("<head>") == 1
    probed = workdir / f"probe-{page.name}"
    probed.write_text(text.replace("<head>", "<head>\n" + PROBE, 1), encoding="utf-8")
    proc = run_chromium(
        chromium, [f"--virtual-time-budget={VIRTUAL_TIME_MS}", "--dump-dom", probed.as_uri()], workdir
    )
    m = re.search(r'<pre id="probe-report">(.*?)</pre>', proc.stdout, re.S)
    assert m, f"the probe did not report (chromium exit {proc.returncode}); stderr: {proc.stderr[-2000:]}"
    import html

    return json.loads(html.unescape(m.group(1)))


def screenshot(chromium: str, page: Path, out: Path, workdir: Path, size=(1300, 2600)) -> Path:
    proc = run_chromium(
        chromium,
        [
            f"--virtual-time-budget={VIRTUAL_TIME_MS}",
            f"--screenshot={out}",
            f"--window-size={size[0]},{size[1]}",
            page.as_uri(),
        ],
        workdir,
    )
    assert out.exists() and out.stat().st_size > 10_000, (
        f"no screenshot (chromium exit {proc.returncode}): {proc.stderr[-2000:]}"
    )
    return out


def assert_all_drawn(report: dict, n_expected: int) -> None:
    assert report["plotly"] == "object", "plotly.js did not load (offline page without it embedded?)"
    assert report["errors"] == [], f"JavaScript errors: {report['errors']}"
    assert len(report["plots"]) == n_expected, [p["id"] for p in report["plots"]]
    for p in report["plots"]:
        assert p["svg"] >= 1, f"{p['id']}: no SVG drawn"
        assert p["traces"] >= 1 and p["drawn"] >= 1, f"{p['id']}: no trace drawn ({p})"
    assert all(m["ok"] for m in report["menus"]), [m for m in report["menus"] if not m["ok"]]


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


def test_report_opens_without_errors_and_draws_every_plot(chromium, pages, shots):
    rep = probe_page(chromium, pages["report"], pages["dir"])
    # 5 paper maps, feasibility map, Pareto plot, 1 transient figure
    assert_all_drawn(rep, 8)
    shot = screenshot(chromium, pages["report"], shots / "report.png", pages["dir"])
    assert shot.exists()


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
    assert _in_ci()
    monkeypatch.setenv("CI", "")
    assert not _in_ci()
    monkeypatch.setenv("CI", "false")
    assert not _in_ci()
    assert "apt-get install -y chromium" in INSTALL_HINT
