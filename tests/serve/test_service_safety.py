"""The server's safety: it binds 127.0.0.1 unless told otherwise (and then warns: no
authentication), a run's process that dies fails its job and not the server, Ctrl-C stops the
server and its running job within seconds, and nothing but explorer.serve imports dash."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import urllib.request

import pytest
from helpers.server import PAPER, ROOT, SMALL_STUDY, Server

from explorer.core.workers import _alive  # a zombie has exited (tests/core/test_workers.py)

pytest.importorskip("dash")

#: a study whose run takes long enough to be caught running (a finer grid, three designs)
SLOW_STUDY = SMALL_STUDY.replace("n = 15", "n = 41").replace("top_k = 1", "top_k = 3")


def _get(url):
    with urllib.request.urlopen(url, timeout=30) as r:
        return r.status, json.loads(r.read())


def _post(url, body):
    req = urllib.request.Request(
        url, data=json.dumps(body).encode(), headers={"Content-Type": "application/json"}, method="POST"
    )
    with urllib.request.urlopen(req, timeout=30) as r:
        return r.status, json.loads(r.read())


def _running_job(server) -> dict:
    status, job = _post(server.url + "api/runs", {"study": SLOW_STUDY})
    assert status == 202
    end = time.monotonic() + 60
    while time.monotonic() < end:
        _s, j = _get(server.url + f"api/runs/{job['id']}")
        if j["status"] == "running" and j["pid"]:
            return j
        assert j["status"] in ("queued", "running"), j
        time.sleep(0.2)
    pytest.fail("the run did not start")


def test_binds_loopback_by_default_without_warning(tmp_path):
    s = Server(PAPER, workspace=tmp_path / "ws")
    try:
        assert s.url.startswith("http://127.0.0.1:")
        assert "warning" not in s.output()
        status, rec = _get(s.url + "api/evaluate?A_r0=0.1&d=1&bender=CMBR08")
        assert status == 200 and rec["bender"] == "CMBR08"
    finally:
        s.stop()


def test_another_host_prints_the_no_authentication_warning(tmp_path):
    from explorer.serve import host_warning

    assert host_warning("127.0.0.1") is None and host_warning("localhost") is None
    assert "no authentication" in host_warning("0.0.0.0")
    s = Server(PAPER, "--host", "0.0.0.0", workspace=tmp_path / "ws")
    try:
        out = s.output()
        assert "warning: listening on 0.0.0.0: there is no authentication" in out
    finally:
        s.stop()


@pytest.mark.slow
@pytest.mark.timed
def test_a_dying_worker_fails_its_job_not_the_server(tmp_path):
    s = Server(PAPER, workspace=tmp_path / "ws")
    try:
        job = _running_job(s)
        os.kill(job["pid"], signal.SIGKILL)
        end = time.monotonic() + 30
        while time.monotonic() < end:
            _s, j = _get(s.url + f"api/runs/{job['id']}")
            if j["status"] != "running":
                break
            time.sleep(0.2)
        assert j["status"] == "failed" and "died (SIGKILL)" in j["error"], j
        status, rec = _get(s.url + "api/evaluate?A_r0=0.1&d=1&bender=CMBR08")  # the server goes on
        assert status == 200 and rec["feasible"] is True
        assert s.proc.poll() is None
    finally:
        s.stop()


@pytest.mark.slow
@pytest.mark.timed
def test_ctrl_c_stops_the_server_and_its_job_within_seconds(tmp_path):
    s = Server(PAPER, workspace=tmp_path / "ws")
    job = _running_job(s)
    took = s.stop(signal.SIGINT)
    assert s.proc.returncode == 0, s.output()
    assert took < 10.0, took
    end = time.monotonic() + 5
    while _alive(job["pid"]) and time.monotonic() < end:
        time.sleep(0.1)
    assert not _alive(job["pid"])
    assert "stopping" in s.output() and "Traceback" not in s.output()


def test_no_module_but_explorer_serve_imports_dash():
    """Importing the package and every command but serve loads no dash (the optional extra)."""
    code = (
        "import sys, importlib, pkgutil, explorer, explorer.api, explorer.cli.commands as c\n"
        "for name, (mod, _h) in c.COMMANDS.items():\n"
        "    importlib.import_module(mod)\n"
        "import explorer.pipeline, explorer.plots\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('dash', 'flask'))\n"
        "print(bad)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"
