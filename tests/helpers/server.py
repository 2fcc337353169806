"""A real ``explorer serve`` in a child process on a free loopback port, for the serve tests."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

from helpers.cli import default_sigint

ROOT = Path(__file__).resolve().parents[2]
PAPER = str(ROOT / "studies" / "paper.toml")

#: a study small enough to run in seconds: a coarse grid, one design confirmed on one step
SMALL_STUDY = """
[study]
name = "small"
[design_space]
A_r0 = { min = "0.05 mm^2", max = "0.4 mm^2", n = 15, scale = "lin" }
d = { min = "0.4 mm", max = "1.6 mm", n = 13, scale = "lin" }
x0 = "fail-safe"
benders = ["CMBR08", "CMBR07"]
[ranking]
top_k = 1
[tests]
steps = ["0.5 mm"]
sines = []
[tuning]
mode = "fixed"
[unknowns]
enabled = false
[execution]
backend = "serial"
"""

CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]


class Server:
    """``explorer serve ARGS`` until :meth:`stop`; ``url`` once it listens."""

    def __init__(self, *args, workspace, env=None, timeout: float = 60.0):
        cmd = [sys.executable, "-m", "explorer.cli", "serve", *map(str, args), "--port", "0"]
        cmd += ["--workspace", str(workspace)]
        e = {**os.environ, "PYTHONPATH": str(ROOT), **(env or {})}
        self.log = Path(workspace).parent / f"serve-{os.getpid()}-{time.monotonic_ns()}.log"
        self._f = open(self.log, "w+", encoding="utf-8")  # noqa: SIM115 (closed in stop)
        # SIGINT at its default in the server (default_sigint): else, in a suite started in the
        # background, the Ctrl-C of test_service_safety.py is ignored and the server killed after 15 s
        self.proc = subprocess.Popen(
            cmd, stdout=self._f, stderr=subprocess.STDOUT, env=e, cwd=ROOT, preexec_fn=default_sigint
        )
        end = time.monotonic() + timeout
        self.url = None
        while time.monotonic() < end and self.proc.poll() is None:
            m = re.search(r"on (http://\S+/)", self.log.read_text(encoding="utf-8"))
            if m:
                self.url = m.group(1)
                break
            time.sleep(0.1)
        if self.url is None:
            self.stop()
            raise RuntimeError(f"explorer serve did not start:\n{self.log.read_text(encoding='utf-8')}")

    def output(self) -> str:
        return self.log.read_text(encoding="utf-8")

    def stop(self, sig=signal.SIGINT, timeout: float = 15.0) -> float:
        """Send ``sig``; the seconds until the server exited."""
        t0 = time.monotonic()
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
        self._f.close()
        return time.monotonic() - t0
