"""The batch pipeline: confirmation table, requirements, cache and resume, failure isolation,
identical results whatever the backend (serial, loky, a real two-worker dask LocalCluster)."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

import explorer
from explorer.core.errors import StudyError
from explorer.pipeline import Cache, build_tasks, run_pipeline, run_tasks

ROOT = Path(__file__).resolve().parent.parent

SMALL = """
[study]
name = "small"
[design_space]
A_r0 = { min = "0.08 mm^2", max = "0.2 mm^2", n = 13 }
d = { min = "0.6 mm", max = "1.2 mm", n = 13 }
benders = ["CMBR05", "CMBR08"]
[ranking]
top_k = 2
[tests]
steps = ["1 mm"]
sines = ["50 Hz"]
sine_cycles = 1
sine_settling_cycles = 1
[requirements]
rise_time_ms = "<= 7"
overshoot_pct = "<= 10"
phase_lag_deg_at_50Hz = "<= 1"
# the study's own gains and no bands (issue 11 has its own tests): a changed gain is a new run
[tuning]
mode = "fixed"
[unknowns]
enabled = false
"""


def small_study(tmp_path, extra=""):
    p = tmp_path / "small.toml"
    p.write_text(SMALL + extra)
    return explorer.load_study(p)


def test_confirmed_table_and_requirements(tmp_path):
    study = small_study(tmp_path)
    res = run_pipeline(study, tmp_path / "out", backend="serial", report=False)
    c = pd.read_csv(tmp_path / "out" / "confirmed.csv")
    assert len(c) == 2 and c["success"].all()
    for col in [
        "qvr_max_lpm",
        "stroke_margin_um",
        "rise_time_ms_at_1mm",
        "overshoot_pct_at_1mm",
        "q_null_lpm_at_1mm",
        "phase_lag_deg_at_50Hz",
        "requirements_pass",
        "failed_requirements",
    ]:
        assert col in c.columns
    # the 1-degree phase-lag requirement cannot be met: it is named as the failing one
    assert not c["requirements_pass"].any()
    assert c["failed_requirements"].str.contains("phase_lag_deg_at_50Hz").all()
    ranked = pd.read_csv(tmp_path / "out" / "ranked.csv")
    assert (
        list(ranked["confirmed"].iloc[:2]) == ["fail", "fail"] and ranked["confirmed"].iloc[2:].isna().all()
    )
    assert res.n_failures == 0


def test_the_optimum_is_confirmed_too(tmp_path):
    study = small_study(tmp_path, '[optimise]\npoints = 5\n[optimise.requirements]\nqvr_max = "1.2 L/min"\n')
    res = run_pipeline(study, tmp_path / "out", backend="serial", report=False)
    c = res.confirmed
    opt = c[c["source"] == "optimiser"]
    assert len(opt) == 1 and opt["rank"].iloc[0] == 0 and opt["success"].iloc[0]
    assert opt["bender"].iloc[0] == res.optimum.optimum["bender"]
    assert (tmp_path / "out" / "optimum.json").exists() and (tmp_path / "out" / "pareto.csv").exists()


def test_rerun_recomputes_nothing(tmp_path):
    study = small_study(tmp_path)
    first = run_pipeline(study, tmp_path / "out", backend="serial", report=False)
    assert first.computed == 4
    again = run_pipeline(study, tmp_path / "out", backend="serial", report=False)
    assert again.computed == 0
    pd.testing.assert_frame_equal(first.confirmed, again.confirmed)
    # a changed model parameter is a new simulation
    changed = small_study(tmp_path, '[controller]\nK_p = "8 V/mm"\n')
    assert run_pipeline(changed, tmp_path / "out", backend="serial", report=False).computed == 4


def test_failed_simulation_marks_its_row(tmp_path):
    study = small_study(tmp_path, "[solver]\nmax_steps = 20\n")
    res = run_pipeline(study, tmp_path / "out", backend="serial", report=False)
    assert res.n_failures == 4
    c = res.confirmed
    assert (~c["success"]).all() and (c["confirmed_status"] == "error").all()
    assert c["failures"].str.len().gt(0).all()


def test_cli_scheduler_needs_dask(tmp_path):
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "explorer.cli",
            "run",
            str(ROOT / "studies" / "paper.toml"),
            "--backend",
            "loky",
            "--scheduler",
            "tcp://127.0.0.1:1",
            "--out",
            str(tmp_path / "o"),
        ],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert r.returncode == 2 and "needs --backend dask" in r.stderr and not (tmp_path / "o").exists()


def test_cli_reports_failures_in_exit_status(tmp_path):
    p = tmp_path / "small.toml"
    p.write_text(SMALL + "[solver]\nmax_steps = 20\n")
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "explorer.cli",
            "run",
            str(p),
            "--out",
            str(tmp_path / "o"),
            "--backend",
            "serial",
        ],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert r.returncode == 3 and "completed with 4 failures" in r.stdout, r.stdout + r.stderr


def _numeric(frame):
    return frame.drop(columns=[c for c in frame.columns if c.startswith("history_at_")])


def test_same_results_serial_loky_dask(tmp_path):
    study = small_study(tmp_path)
    sr = explorer.run_study(study)
    tasks = build_tasks(study, sr.ranked, study.sections["tests"])
    out = {}
    for backend in ("serial", "loky", "dask"):
        res = run_tasks(tasks, Cache(tmp_path / backend), backend=backend, jobs=2, progress=False)
        out[backend] = {k: (v["success"], v["metrics"]) for k, v in res.items()}
    assert out["serial"] == out["loky"] == out["dask"]  # value for value
    assert len(out["serial"]) == 4


def test_killed_run_resumes_without_redoing_work(tmp_path):
    p = tmp_path / "small.toml"
    p.write_text(SMALL.replace("top_k = 2", "top_k = 4"))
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


@pytest.mark.parametrize(
    "text, fragment",
    [
        ('[requirements]\nrise_tme_ms = "<= 7"\n', "did you mean 'rise_time_ms'"),
        ('[requirements]\nrise_time_ms = "about 7"\n', "write a bound"),
        ('[tests]\nsteps = ["1 bar"]\n', "[tests].steps[0]"),
        ('[tests]\nsine = ["50 Hz"]\n', "did you mean 'sines'"),
        ('[execution]\nbackend = "ray"\n', "'loky', 'serial' or 'dask'"),
    ],
)
def test_bad_pipeline_sections(tmp_path, text, fragment):
    p = tmp_path / "s.toml"
    p.write_text(text)
    with pytest.raises(StudyError) as exc:
        explorer.load_study(p)
    assert fragment in str(exc.value) and str(p) in str(exc.value)


def test_cli_simulate_json_contract(tmp_path):
    plot = tmp_path / "step.html"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "explorer.cli",
            "simulate",
            str(ROOT / "studies" / "paper.toml"),
            "--Ar0",
            "0.1",
            "--d",
            "1.0",
            "--bender",
            "CMBR08",
            "--step",
            "1",
            "--json",
            "--plot",
            str(plot),
        ],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    for key in [
        "rise_time_ms",
        "overshoot_pct",
        "settling_time_ms",
        "x_open_max_mm",
        "v_max_mps",
        "qv_max_lpm",
        "q_null_lpm",
        "Q_setpoint_lpm",
        "success",
        "message",
    ]:
        assert key in out
    assert out["success"] is True
    # docs/model.md: at the 1 mm step the largest opening and velocity come close to x_max and v_max
    assert out["x_open_max_mm"] == pytest.approx(0.05406, rel=0.15)
    assert out["v_max_mps"] == pytest.approx(0.25, rel=0.15)
    html = plot.read_text()
    assert "<script src=" not in html and "Plotly.newPlot" in html  # self-contained


def test_cli_simulate_sine_and_errors(tmp_path):
    base = [
        sys.executable,
        "-m",
        "explorer.cli",
        "simulate",
        str(ROOT / "studies" / "paper.toml"),
        "--Ar0",
        "0.1",
        "--d",
        "1.0",
        "--bender",
        "CMBR08",
    ]
    r = subprocess.run(base + ["--sine", "50", "--json"], capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["success"] and 0 < out["phase_lag_deg"] < 90 and out["amplitude_ratio_db"] < 0
    bad = [
        sys.executable,
        "-m",
        "explorer.cli",
        "simulate",
        str(ROOT / "studies" / "paper.toml"),
        "--Ar0",
        "0.03",
        "--d",
        "1.0",
        "--bender",
        "CMBR08",
        "--step",
        "1",
    ]
    r = subprocess.run(bad, capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 2 and "no operating point" in r.stderr and "Traceback" not in r.stderr


def test_cli_maps_writes_self_contained_page(tmp_path):
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "explorer.cli",
            "maps",
            str(ROOT / "studies" / "paper.toml"),
            "--out",
            str(tmp_path / "m"),
        ],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert r.returncode == 0, r.stderr
    page = (tmp_path / "m" / "maps.html").read_text()
    # every figure (5 paper maps, the feasibility map, the Pareto plot) packed, drawn by the page's loader
    assert "<script src=" not in page and page.count('class="explorer-figure"') == 7


def test_cli_maps_png_export(tmp_path):
    """Static PNGs through kaleido (a test extra; it drives the Chromium the browser tests use)."""
    pytest.importorskip("kaleido", reason="kaleido is optional: pip install kaleido")
    import shutil

    if shutil.which("chromium") is None and not os.environ.get("CI"):
        pytest.skip("needs Chromium: apt-get install -y chromium")
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "explorer.cli",
            "maps",
            str(ROOT / "studies" / "paper.toml"),
            "--out",
            str(tmp_path / "m"),
            "--png",
        ],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert r.returncode == 0, r.stderr
    pngs = sorted((tmp_path / "m" / "png").glob("*.png"))
    # every figure of the report the maps command draws (issue 15): 5 maps, feasibility, Pareto
    assert len(pngs) == 7 and all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in pngs)
    assert "Traceback" not in r.stderr


def test_pool_run_with_early_bands_equals_the_serial_run(tmp_path):
    """With bands, the loky run starts the pool at once, runs the confirmation and then the bands
    of the sweep's designs in the background while this process runs the optimiser, the
    optimum's runs and its band (run.py's early path): the confirmed table and every band equal
    the serial run's, value for value."""
    # 64 sample points: 2 sweep designs and a reference x 2 tests x 64 = 384 band runs, three
    # batches of STOP_CHUNK in the pool; the optimum's band runs here
    text = (
        SMALL.replace("[unknowns]\nenabled = false\n", "[unknowns]\nsamples = 64\n")
        + '[optimise]\nobjective = "stroke_margin"\npoints = 5\n[execution]\nmin_parallel = 0\n'
        + '[[reference_designs]]\nname = "paper"\nA_r0 = "0.1 mm^2"\nd = "1 mm"\nbender = "CMBR08"\n'
    )
    p = tmp_path / "bands.toml"
    p.write_text(text)
    study = explorer.load_study(p)
    out = {}
    for backend in ("serial", "loky"):
        run_pipeline(study, tmp_path / backend, backend=backend, jobs=2, report=False, progress=False)
        out[backend] = (
            _numeric(pd.read_csv(tmp_path / backend / "confirmed.csv")),
            pd.read_csv(tmp_path / backend / "bands.csv"),
        )
    assert {0, -1} <= set(out["loky"][1]["rank"])  # the optimum's band (run here) and the reference's
    pd.testing.assert_frame_equal(out["serial"][0], out["loky"][0])
    pd.testing.assert_frame_equal(out["serial"][1], out["loky"][1])


def test_background_raises_each_error_where_it_is_waited_for():
    from explorer.pipeline.scheduling import Background

    def boom():
        raise ValueError("second failed")

    b = Background(lambda: 1, boom).start()
    assert b.first() == 1
    with pytest.raises(ValueError, match="second failed"):
        b.second()
    ran = []
    b = Background(lambda: 1 / 0, lambda: ran.append(1)).start()
    with pytest.raises(ZeroDivisionError):
        b.first()
    with pytest.raises(ZeroDivisionError):
        b.second()  # waits for the thread: the first call's error again
    assert ran == []  # an error in the first call skips the second
