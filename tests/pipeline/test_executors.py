"""Where the simulations run (explorer.pipeline.executors): the same results serial, loky and
on a two-worker dask cluster; a failed simulation is a record; the background's errors."""

import threading

import pytest

import explorer
from explorer.pipeline import Cache, build_tasks, executors, run_pipeline, run_tasks, scheduling


def test_failed_simulation_marks_its_row(tmp_path, small_study):
    study = small_study("[solver]\nmax_steps = 20\n")
    res = run_pipeline(study, tmp_path / "out", backend="serial", report=False)
    assert res.n_failures == 4
    c = res.confirmed
    assert (~c["success"]).all() and (c["confirmed_status"] == "error").all()
    assert c["failures"].str.len().gt(0).all()


@pytest.mark.slow
def test_same_results_serial_loky_dask(tmp_path, small_study, monkeypatch):
    """Value for value, each backend in stoppable batches (of 3 here, 4 tasks): on dask, every
    batch of the call on the one cluster it opens (outside a run: its own)."""
    study = small_study()
    sr = explorer.run_study(study)
    tasks = build_tasks(study, sr.ranked, study.sections["tests"])
    monkeypatch.setattr(scheduling, "STOP_CHUNK", 3)
    opened = []
    real_open = executors._open_dask
    monkeypatch.setattr(executors, "_open_dask", lambda *a: opened.append(a) or real_open(*a))
    out = {}
    for backend in ("serial", "loky", "dask"):
        res = run_tasks(
            tasks, Cache(tmp_path / backend), backend=backend, jobs=2, progress=False, stop=threading.Event()
        )
        out[backend] = {k: (v["success"], v["metrics"]) for k, v in res.items()}
    assert out["serial"] == out["loky"] == out["dask"]  # value for value
    assert len(out["serial"]) == 4
    assert opened == [(2, None)]  # two batches, one LocalCluster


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
