"""A study started from the page runs on the server's backend: here a Dask cluster whose
address the server was given (``explorer serve --backend dask --scheduler ADDRESS``). The job's
simulations reach that cluster's scheduler, and its answer equals, value for value, the same study
run serially in this process."""

from __future__ import annotations

import time

import pytest
from helpers.server import SMALL_STUDY

pytestmark = pytest.mark.slow


def _wait(job, timeout_s: float = 600.0):
    t0 = time.monotonic()
    while job.status in ("queued", "running"):
        if time.monotonic() - t0 > timeout_s:
            raise AssertionError(f"job still {job.status} after {timeout_s:.0f} s")
        time.sleep(0.5)
    return job


def test_a_job_on_dask_gives_the_serial_answer(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    import explorer
    from explorer.serve.jobs import JobQueue

    path = tmp_path / "small.toml"
    path.write_text(SMALL_STUDY, encoding="utf-8")
    study = explorer.load_study(path)
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        queue = JobQueue(tmp_path / "runs", backend="dask", jobs=2, scheduler=cluster.scheduler_address)
        try:
            job = _wait(queue.submit(study, SMALL_STUDY))
        finally:
            queue.shutdown()
        assert job.status == "done", job.error
        # the job's simulations ran on this cluster: its search rounds streamed there, a design's
        # runs several to a task (_run_calls), their histories sent back with their records
        prefixes = list(cluster.scheduler.task_prefixes)
        assert any("run_calls" in k for k in prefixes), prefixes

    serial = tmp_path / "serial"
    explorer.run_pipeline(study, serial, backend="serial", progress=False)
    for name in ("recommendation.json", "confirmed.csv", "requirements.csv", "ranked.csv"):
        got = (job.out_dir / name).read_text(encoding="utf-8")
        want = (serial / name).read_text(encoding="utf-8")
        assert got == want, name
