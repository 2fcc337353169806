"""Light self-contained HTML pages of plotly figures.

A page embeds plotly.js once, gzip-compressed and base64-encoded (1.9 MB instead of 4.8 MB), and
each figure's JSON the same way; a small script at the end of the page inflates them with the
browser's own ``DecompressionStream`` (Chrome/Edge 80+, Firefox 113+, Safari 16.4+) and draws
the figures one after the other, in page order, letting the browser paint between two figures,
so the first plot shows while the others are still being drawn. Rendering is lazy by section:
the figures on the first screen are drawn first, then any figure the reader scrolls to (an
``IntersectionObserver``), the others in page order meanwhile; a drawn figure's ``<div>`` gets
``data-drawn="1"``. Nothing is fetched: the page
works offline, from a file or a mail attachment. A figure written by plotly's own ``to_html``
(``include_plotlyjs=False``) inside the body works too: its inline script is packed the same way
and run by the loader in page order (and a stand-in ``Plotly`` in the head queues any drawing call
made before plotly.js is in).

The script records its times (``performance.now()``, ms since navigation start) in
``window.explorerTimes`` (``plotly_ms``, ``first_plot_ms``, ``first_screen_ms``, ``figures_ms``, ``order``,
``all_plots_ms``) and resolves the promise ``window.explorerReady`` when every figure is drawn,
``window.explorerFirstPlot`` when the first one is and ``window.explorerFirstScreen`` when those on the
first screen are (the browser tests wait on them).
"""

from __future__ import annotations

import base64
import functools
import gzip
import html
import json
import re

import plotly.graph_objects as go
import plotly.io as pio
from plotly.offline import get_plotlyjs

from explorer.plots._style import FIGURE_CONFIG

__all__ = [
    "page_html",
    "figure_block",
    "pack_inline_figures",
    "packed_plotlyjs",
    "pack",
    "unpack",
    "LOADER_JS",
    "SHIM_JS",
]


def pack(text: str) -> str:
    """gzip (level 6: level 9 makes the report 0.15 % smaller at 1.4x the time) then base64 of
    ``text``: what the page embeds."""
    return base64.b64encode(gzip.compress(text.encode("utf-8"), 6, mtime=0)).decode("ascii")


def unpack(b64: str) -> str:
    """Inverse of :func:`pack` (tests read a page's figures back with it)."""
    return gzip.decompress(base64.b64decode(b64)).decode("utf-8")


@functools.lru_cache(maxsize=1)
def packed_plotlyjs() -> str:
    """The plotly.js bundle of the installed plotly, packed (computed once a process)."""
    return pack(get_plotlyjs())


#: inflates plotly.js and draws every figure of the page in order (see the module docstring)
LOADER_JS = r"""
(function () {
  "use strict";
  var times = window.explorerTimes = {};
  var firstDrawn, screenDrawn;
  window.explorerFirstPlot = new Promise(function (r) { firstDrawn = r; });
  window.explorerFirstScreen = new Promise(function (r) { screenDrawn = r; });
  function inflate(b64) {
    var bin = atob(b64.trim()), n = bin.length, u = new Uint8Array(n);
    for (var i = 0; i < n; i++) u[i] = bin.charCodeAt(i);
    var stream = new Blob([u]).stream().pipeThrough(new DecompressionStream("gzip"));
    return new Response(stream).text();
  }
  // a macrotask between two figures: the browser lays out, paints and scrolls meanwhile
  function paint() { return new Promise(function (r) { setTimeout(r, 0); }); }
  function fail(msg) {
    document.querySelectorAll(".plotly-graph-div").forEach(function (gd) {
      gd.textContent = msg; gd.style.height = "auto"; gd.style.color = "#a00";
    });
  }
  // the element that holds a figure on the page (what the reader scrolls to)
  function holder(spec) {
    if (spec.classList.contains("explorer-figure")) return document.getElementById(spec.getAttribute("data-div"));
    return spec.parentNode || spec;
  }
  function onScreen(el) {
    var r = el.getBoundingClientRect();
    return r.bottom > 0 && r.top < (window.innerHeight || document.documentElement.clientHeight);
  }
  async function draw(spec) {
    if (spec.classList.contains("explorer-inline")) {
      // a packed inline script of plotly's to_html: run it, wait for the figures it draws
      var code = await inflate(spec.textContent), pending = [], real = Plotly.newPlot;
      Plotly.newPlot = function () { var p = real.apply(Plotly, arguments); pending.push(p); return p; };
      try {
        var s = document.createElement("script");
        s.textContent = code;
        spec.parentNode.insertBefore(s, spec);
      } finally { Plotly.newPlot = real; }
      await Promise.all(pending);
    } else {
      var fig = JSON.parse(await inflate(spec.textContent));
      var gd = document.getElementById(spec.getAttribute("data-div"));
      await Plotly.newPlot(gd, fig.data, fig.layout || {}, fig.config || {});
      gd.setAttribute("data-drawn", "1");
    }
  }
  window.explorerReady = (async function () {
    if (typeof DecompressionStream === "undefined") {
      fail("This page needs a browser with DecompressionStream (Chrome/Edge 80+, Firefox 113+, Safari 16.4+).");
      throw new Error("DecompressionStream is not available");
    }
    var specs = Array.prototype.slice.call(document.querySelectorAll("script.explorer-figure, script.explorer-inline"));
    var done = specs.map(function () { return false; });
    // lazy rendering by section: the figures on screen first, then the one scrolled to, the
    // others in page order while the reader reads (each figure a task of its own)
    var holders = specs.map(holder);
    var wanted = holders.map(onScreen);
    var firstScreen = wanted.slice();
    if (!firstScreen.some(Boolean)) { times.first_screen_ms = performance.now(); screenDrawn(times.first_screen_ms); }
    if ("IntersectionObserver" in window) {
      var io = new IntersectionObserver(function (entries) {
        entries.forEach(function (e) {
          if (e.isIntersecting) { var k = holders.indexOf(e.target); if (k >= 0) wanted[k] = true; }
        });
      }, {rootMargin: "300px 0px"});
      holders.forEach(function (h) { io.observe(h); });
    }
    if (!window.Plotly || window.Plotly.__explorerShim) {
      var code = await inflate(document.getElementById("explorer-plotlyjs").textContent);
      var s = document.createElement("script");
      s.textContent = code;
      document.head.appendChild(s);
    }
    times.plotly_ms = performance.now();
    times.figures_ms = [];
    times.order = [];
    for (var n = 0; n < specs.length; n++) {
      var i = -1;
      for (var k = 0; k < specs.length; k++) if (!done[k] && wanted[k]) { i = k; break; }
      if (i < 0) for (var k2 = 0; k2 < specs.length; k2++) if (!done[k2]) { i = k2; break; }
      await draw(specs[i]);
      done[i] = true;
      await paint();
      times.figures_ms.push(performance.now());
      times.order.push(i);
      if (n === 0) { times.first_plot_ms = performance.now(); firstDrawn(times.first_plot_ms); }
      if (times.first_screen_ms === undefined && firstScreen.every(function (w, j) { return !w || done[j]; })) {
        times.first_screen_ms = performance.now(); screenDrawn(times.first_screen_ms);
      }
    }
    if (io) io.disconnect();
    // figures written by plotly's own to_html (an inline Plotly.newPlot) queued on the shim
    var queued = window.__explorerQueued || [];
    for (var q = 0; q < queued.length; q++) {
      try { await Plotly.newPlot.apply(null, queued[q][0]); queued[q][1](); } catch (e) { queued[q][2](e); throw e; }
      await paint();
    }
    times.all_plots_ms = performance.now();
    if (!specs.length) firstDrawn(null);
    return specs.length;
  })();
  window.explorerReady.catch(function (e) { console.error("explorer page: " + e); });
})();
"""


#: first in <head>: a stand-in ``Plotly`` that queues the ``Plotly.newPlot`` calls of figures
#: written by plotly's own ``to_html`` (an inline script run while the page is parsed, before
#: plotly.js is inflated); the loader draws them once plotly.js is in
SHIM_JS = r"""
(function () {
  var queued = window.__explorerQueued = [];
  window.Plotly = {__explorerShim: true, newPlot: function () {
    var args = arguments;
    return new Promise(function (resolve, reject) { queued.push([args, resolve, reject]); });
  }};
})();
"""


def figure_block(fig: go.Figure, div_id: str) -> str:
    """A figure's ``<div>`` (sized as the figure) and its packed JSON, drawn by the page's loader."""
    spec = json.loads(pio.to_json(fig, validate=False))
    spec["config"] = dict(FIGURE_CONFIG)
    height = (spec.get("layout") or {}).get("height") or 450
    div_id = html.escape(div_id, quote=True)
    return (
        f'<div id="{div_id}" class="plotly-graph-div" style="height:{int(height)}px; width:100%;"></div>\n'
        f'<script type="application/gzip+base64" class="explorer-figure" data-div="{div_id}">'
        f"{pack(json.dumps(spec, separators=(',', ':')))}</script>"
    )


#: an inline script of plotly's own ``to_html`` (``include_plotlyjs=False``): a figure's drawing call
_INLINE_PLOT = re.compile(
    r'<script(?: type="text/javascript")?>((?:(?!</script>).)*?Plotly\.newPlot\((?:(?!</script>).)*)</script>',
    re.S,
)


def pack_inline_figures(body: str) -> str:
    """``body`` with each inline ``Plotly.newPlot`` script of plotly's ``to_html`` packed like a
    :func:`figure_block` (the loader runs it once plotly.js is in): such figures weigh a third."""
    return _INLINE_PLOT.sub(
        lambda m: (
            f'<script type="application/gzip+base64" class="explorer-inline">{pack(m.group(1))}</script>'
        ),
        body,
    )


def page_html(title: str, body: str, *, css: str = "") -> str:
    """A whole page: ``body`` (HTML holding :func:`figure_block` s; figures of plotly's own
    ``to_html`` are packed too, :func:`pack_inline_figures`), plotly.js packed once, the loader
    last."""
    body = pack_inline_figures(body)
    return (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        f"<title>{html.escape(title)}</title>\n"
        + (f"<style>{css}</style>\n" if css else "")
        + f"<script>{SHIM_JS}</script>\n"
        + "</head>\n<body>\n"
        + body
        + "\n"
        # plotly.js, once for every figure of the page, packed (works offline)
        + f'<script type="application/gzip+base64" id="explorer-plotlyjs">{packed_plotlyjs()}</script>\n'
        + f"<script>{LOADER_JS}</script>\n</body>\n</html>\n"
    )
