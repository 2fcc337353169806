"""The run's on-disk results (explorer.pipeline.cache): a rerun recomputes nothing, a killed run
resumes without redoing finished work."""

import json
import os
import signal
import subprocess
import sys
import time

import pandas as pd
import pytest

from explorer.pipeline import run_pipeline


@pytest.mark.slow
def test_rerun_recomputes_nothing(tmp_path, small_study):
    study = small_study()
    first = run_pipeline(study, tmp_path / "out", backend="serial", report=False)
    assert first.computed == 4
    again = run_pipeline(study, tmp_path / "out", backend="serial", report=False)
    assert again.computed == 0
    pd.testing.assert_frame_equal(first.confirmed, again.confirmed)
    # a changed model parameter is a new simulation
    changed = small_study('[controller]\nK_p = "8 V/mm"\n')
    assert run_pipeline(changed, tmp_path / "out", backend="serial", report=False).computed == 4


@pytest.mark.slow
def test_killed_run_resumes_without_redoing_work(tmp_path, small_study_text):
    p = tmp_path / "small.toml"
    p.write_text(small_study_text.replace("top_k = 2", "top_k = 4"))
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "explorer.cli", "run", str(p), "--out", str(out), "--backend", "serial"]
    proc = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    cache = out / "cache"
    deadline = time.time() + 120
    while time.time() < deadline and len(list(cache.glob("*.json"))) < 2:
        time.sleep(0.02)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    done = sorted(cache.glob("*.json"))
    assert 2 <= len(done) < 8, "the run was not caught mid-way"
    stamps = {f.name: f.stat().st_mtime_ns for f in done}
    for f in done:
        json.loads(f.read_text())  # every finished record is whole
    assert not (out / "confirmed.csv").exists()
    r = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    assert f"{8 - len(done)} simulations run, {len(done)} from the cache" in r.stdout
    for f in done:  # finished work untouched
        assert f.stat().st_mtime_ns == stamps[f.name]
    assert len(list(cache.glob("*.json"))) == 8 and not list(cache.glob(".*.tmp"))
    assert len(pd.read_csv(out / "confirmed.csv")) == 4
