"""Headless Chromium for the browser tests: find it, open a page with a probe injected (every
error recorded, every plot draw-checked, every updatemenu button pressed through plotly's own
methods), take a screenshot.

Needs Debian's ``chromium`` (``apt-get install -y chromium``); set ``EXPLORER_CHROMIUM`` to use
another binary. The ``chromium`` fixture (tests/conftest.py) skips without a browser, except under
CI (``CI`` set), where it fails.
"""

from __future__ import annotations

import html
import json
import os
import re
import select
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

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


def in_ci() -> bool:
    return os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no")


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


class DevToolsBrowser:
    """Headless Chromium driven over ``--remote-debugging-pipe`` (the DevTools protocol on file
    descriptors 3 and 4, NUL-separated JSON), in real time: ``--dump-dom`` runs pages on virtual
    time, where ``performance.now()`` stops while the page waits on promises. ``flags``: the
    browser's command-line flags; ``view``: (width, height) of the page's viewport, or None for
    the window's."""

    def __init__(self, chromium: str, workdir: Path, flags, view=None):
        self._r_fd, w_browser = os.pipe()  # the browser writes to fd 4
        r_browser, self._w_fd = os.pipe()  # the browser reads from fd 3
        self._profile = tempfile.mkdtemp(prefix="profile-", dir=workdir)
        self.view = view
        cmd = [chromium, *flags, f"--user-data-dir={self._profile}", "--remote-debugging-pipe", "about:blank"]

        def fds():  # in the child: its fd 3 and 4, inheritable
            r, w = os.dup(r_browser), os.dup(w_browser)  # above 4, so dup2 never hits itself
            os.dup2(r, 3)
            os.dup2(w, 4)

        self.t_start = time.perf_counter()
        # fds 3 and 4 are set up after the fork (dup2 makes them inheritable), so keep fds open
        self.proc = subprocess.Popen(
            cmd,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            preexec_fn=fds,
            close_fds=False,
        )
        os.close(r_browser)
        os.close(w_browser)
        self._buf = b""
        self._id = 0
        self.session = None

    def send(
        self, method: str, params: dict | None = None, session: str | None = None, timeout: float = 60.0
    ):
        self._id += 1
        msg = {"id": self._id, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = session
        os.write(self._w_fd, json.dumps(msg).encode() + b"\0")
        deadline = time.monotonic() + timeout
        while True:
            while b"\0" in self._buf:
                raw, self._buf = self._buf.split(b"\0", 1)
                reply = json.loads(raw)
                if reply.get("id") == self._id:
                    assert "error" not in reply, reply
                    return reply["result"]
            left = deadline - time.monotonic()
            assert left > 0, f"no reply to {method} within {timeout} s"
            ready, _, _ = select.select([self._r_fd], [], [], left)
            if ready:
                chunk = os.read(self._r_fd, 1 << 20)
                assert chunk, "the browser closed its pipe"
                self._buf += chunk

    def open(self, url: str) -> None:
        """A new page at ``url`` (with ``view``: sized first, then navigated)."""
        first = "about:blank" if self.view else url
        target = self.send("Target.createTarget", {"url": first})["targetId"]
        self.session = self.send("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
        if self.view:
            w, h = self.view
            metrics = {"width": w, "height": h, "deviceScaleFactor": 1, "mobile": False}
            self.send("Emulation.setDeviceMetricsOverride", metrics, self.session)
            self.send("Page.navigate", {"url": url}, self.session)

    def evaluate(self, expression: str, timeout: float = 60.0):
        """The value of ``expression`` in the page (a promise awaited)."""
        res = self.send(
            "Runtime.evaluate",
            {"expression": expression, "awaitPromise": True, "returnByValue": True},
            self.session,
            timeout,
        )
        assert "exceptionDetails" not in res, res
        return res["result"].get("value")

    def close(self) -> None:
        try:
            self.send("Browser.close", timeout=10)
        except Exception:
            pass
        try:
            self.proc.wait(timeout=10)
        except Exception:
            self.proc.kill()
        os.close(self._r_fd)
        os.close(self._w_fd)
        shutil.rmtree(self._profile, ignore_errors=True)
