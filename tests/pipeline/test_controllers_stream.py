"""A search round streamed on a pool (explorer.pipeline.controllers.stream_round): each design's
tests and band runs queued as soon as its tuning is known. The records are those of the round's
stages run one after the other (tuning, tests, bands), stored where those stages store them, so
that a rerun reads them back; a call that raises cancels what has not started."""

import functools
import math
import threading
from concurrent.futures import ThreadPoolExecutor
from contextlib import ExitStack
from pathlib import Path

import pytest
from helpers.study_files import SMALL_AUTO, write

import explorer
from explorer.core.workers import _alive  # a zombie has exited (tests/core/test_workers.py)
from explorer.inputs.study.requirements import study_requirements
from explorer.inputs.study.tests import resolve_tests
from explorer.pipeline import Cache, build_tasks, controllers, run_tasks
from explorer.pipeline.controllers import (
    StreamedRound,
    band_results,
    band_simulations,
    stream_round,
    tune_tasks,
)

# two designs, each tuned, tested and banded: a round of the search in seconds
TWO = SMALL_AUTO.replace("top_k = 1", "top_k = 2").replace("max_simulations = 20", "max_simulations = 12")


def _without_clocks(rec):
    """A record without what a clock decides (wall times), a NaN as the string "NaN" (a NaN read
    back from a JSON file is another object, and NaN != NaN)."""
    if isinstance(rec, dict):
        return {k: _without_clocks(v) for k, v in rec.items() if "wall" not in str(k)}
    if isinstance(rec, (list, tuple)):
        return [_without_clocks(v) for v in rec]
    if isinstance(rec, float) and math.isnan(rec):
        return "NaN"
    return rec


@pytest.fixture
def round_inputs(tmp_path):
    study = explorer.load_study(write(tmp_path, TWO))
    tests = resolve_tests(study)
    ranked = explorer.run_study(study).ranked
    tasks = build_tasks(study, ranked, tests, 2)
    return study, tests, study_requirements(study, tests), tasks


def _stages(study, tests, reqs, tasks, cache):
    """The round stage by stage, in this process (the path a serial run takes)."""
    tasks, tuned = tune_tasks(study, tasks, tests, reqs, cache)
    results = run_tasks(tasks, cache, backend="serial", progress=False)
    known = band_simulations(study, tasks, tests, cache, tuned)
    bands = band_results(study, tasks, results, tests, cache, tuned, known=known)
    return StreamedRound(tasks, tuned, results, known, bands)


def _same_bands(a: dict, b: dict) -> bool:
    """The same band of every metric of every design, value for value (NaN equal to NaN)."""
    if a.keys() != b.keys():
        return False
    for rank in a:
        fa, fb = a[rank].to_frame(), b[rank].to_frame()
        if not fa.equals(fb):
            return False
    return True


def _streamed(study, tests, reqs, tasks, cache, make=lambda: ThreadPoolExecutor(2), **kw):
    asked = []
    with ExitStack() as stack:

        def executor():
            asked.append(1)
            return stack.enter_context(make())

        out = stream_round(study, tasks, tests, reqs, cache, executor, progress=False, **kw)
    return out, len(asked)


class _Counting(ThreadPoolExecutor):
    """A pool that counts what is submitted to it, by function name."""

    def __init__(self, *a, **kw):
        super().__init__(*a, **kw)
        self.calls = []

    def submit(self, fn, *args, **kw):
        self.calls.append(fn.__name__)
        return super().submit(fn, *args, **kw)


# one run per call, each worker writing its histories (loky); or a design's runs two to a call,
# each history sent back with its record (a remote dask cluster): the same records either way
@pytest.mark.parametrize("chunk, shared_files", [(1, True), (2, False)])
def test_a_streamed_round_makes_the_records_of_the_rounds_stages(
    tmp_path, round_inputs, monkeypatch, chunk, shared_files
):
    study, tests, reqs, tasks = round_inputs
    staged = _stages(study, tests, reqs, tasks, Cache(tmp_path / "staged"))
    real_run, hist_dirs = controllers._run_one, []

    @functools.wraps(real_run)
    def run_spy(task, hist_dir=None):  # where each test's history is written: there, or sent back
        hist_dirs.append(hist_dir)
        return real_run(task, hist_dir)

    monkeypatch.setattr(controllers, "_run_one", run_spy)
    pools, cache = [], Cache(tmp_path / "streamed")
    streamed, asked = _streamed(
        study,
        tests,
        reqs,
        tasks,
        cache,
        lambda: pools.append(_Counting(2)) or pools[-1],
        chunk=chunk,
        shared_files=shared_files,
    )
    assert asked == 1
    # each design's tuning one call; its runs (tests, band runs) one call each or `chunk` to a call
    runs_per_design = len(tasks) // 2 * (1 + study.unknowns.samples)
    per_design = runs_per_design if chunk == 1 else math.ceil(runs_per_design / chunk)
    assert pools[0].calls.count("_tune_one") == 2 and len(pools[0].calls) == 2 + 2 * per_design
    assert set(pools[0].calls) - {"_tune_one"} == ({"_run_calls"} if chunk > 1 else {"_run_one", "band_one"})
    assert len(hist_dirs) == len(tasks) and set(hist_dirs) == {cache.hist if shared_files else None}
    hist = sorted(p.name for p in (tmp_path / "streamed" / "histories").glob("*.npz"))
    assert hist == sorted(p.name for p in (tmp_path / "staged" / "histories").glob("*.npz")) and hist
    assert [t.key for t in streamed.tasks] == [t.key for t in staged.tasks]  # the same tuned controllers
    assert _without_clocks(streamed.tuned) == _without_clocks(staged.tuned)
    assert all(rec["mode"] == "auto" and rec["n_simulations"] > 0 for rec in streamed.tuned.values())
    assert _without_clocks(streamed.results) == _without_clocks(staged.results)
    assert len(streamed.results) == len(tasks) and all(r["success"] for r in streamed.results.values())
    assert _without_clocks(streamed.band_records) == _without_clocks(staged.band_records)
    assert len(streamed.band_records) == 2 * len(tasks)  # two samples of the unknowns per test
    # each design's band, assembled as its last run arrived, is the stage's band of the round
    assert len(streamed.bands) == 2 and _same_bands(streamed.bands, staged.bands)

    # stored where the stages store them: the stages, run on the streamed cache, run nothing
    def refuse(*a, **kw):
        raise AssertionError("a stored tuning was run again")

    monkeypatch.setattr(controllers, "_tune_one", refuse)
    cache = Cache(tmp_path / "streamed")
    again = _stages(study, tests, reqs, tasks, cache)
    assert cache.puts == 0  # no simulation run again
    assert _without_clocks(again.tuned) == _without_clocks(streamed.tuned)
    assert _without_clocks(again.results) == _without_clocks(streamed.results)
    assert _without_clocks(again.band_records) == _without_clocks(streamed.band_records)
    assert _same_bands(again.bands, streamed.bands)


def test_a_round_whose_records_are_all_stored_asks_for_no_pool(tmp_path, round_inputs):
    study, tests, reqs, tasks = round_inputs
    cache = Cache(tmp_path / "c")
    staged = _stages(study, tests, reqs, tasks, cache)

    def no_pool():
        raise AssertionError("a pool was started for a round with nothing to run")

    streamed, asked = _streamed(study, tests, reqs, tasks, cache, no_pool)
    assert asked == 0
    assert _without_clocks(streamed.results) == _without_clocks(staged.results)
    assert _without_clocks(streamed.band_records) == _without_clocks(staged.band_records)
    assert _same_bands(streamed.bands, staged.bands)


def test_a_call_that_raises_cancels_the_rest_of_the_round(tmp_path, round_inputs, monkeypatch):
    study, tests, reqs, tasks = round_inputs

    def bug(*a, **kw):
        raise RuntimeError("a bug in the tuning")

    monkeypatch.setattr(controllers, "_tune_one", bug)
    cache = Cache(tmp_path / "c")
    with pytest.raises(RuntimeError, match="a bug in the tuning"):
        _streamed(study, tests, reqs, tasks, cache, lambda: ThreadPoolExecutor(1))
    # nothing followed the failed tunings: no record of a test or a band run was written
    assert not list(cache.dir.glob("*.json"))
    assert not (cache.dir / "bands").exists() or not list((cache.dir / "bands").glob("*.json"))


def test_a_run_two_designs_need_runs_once_and_serves_both(tmp_path, round_inputs):
    """The same system at two ranks (its runs share their keys): each run is made once, as the
    stage by stage path's run_tasks makes it once, and both designs get their band."""
    import dataclasses

    study, tests, reqs, tasks = round_inputs
    first = [t for t in tasks if t.rank == tasks[0].rank]
    twin = [dataclasses.replace(t, rank=999) for t in first]
    submitted = []

    class Counting(ThreadPoolExecutor):
        def submit(self, fn, *args):
            submitted.append(fn.__name__)
            return super().submit(fn, *args)

    streamed, _ = _streamed(study, tests, reqs, first + twin, Cache(tmp_path / "c"), lambda: Counting(2))
    runs = len(first) * (1 + study.unknowns.samples)  # the design's tests and band runs
    assert submitted.count("_tune_one") == 2  # each rank's tuning (the records are per rank)
    assert len(submitted) - 2 == runs  # but every run once
    assert set(streamed.bands) == {first[0].rank, 999}
    assert _same_bands({0: streamed.bands[first[0].rank]}, {0: streamed.bands[999]})


@pytest.mark.slow
@pytest.mark.timed
def test_an_error_in_a_streamed_round_ends_the_work_the_workers_have_taken(tmp_path):
    """What loky's workers have taken cannot be cancelled: an exception out of loky_executor's
    block ends the workers (as joblib's own loop does when it is aborted), so that nothing runs
    on after the run has stopped, and the next pool is a new one."""
    import os
    import time

    from explorer.pipeline.executors import loky_executor

    def pid_of_a_worker():
        with loky_executor(2) as ex:
            return ex.submit(os.getpid).result()

    before = pid_of_a_worker()
    control = tmp_path / "ran"
    with loky_executor(2) as ex:
        ex.submit(_sleep_then_touch, 0.0, str(control)).result()
    assert control.exists()  # the call runs in a worker when nothing stops it
    marker = tmp_path / "ran on"
    t = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        with loky_executor(2) as ex:
            futs = [ex.submit(_sleep_then_touch, 20.0, str(marker)) for _ in range(2)]
            time.sleep(1.0)  # both taken by the workers
            raise KeyboardInterrupt
    assert time.monotonic() - t < 10
    time.sleep(21.0 - (time.monotonic() - t))
    assert not marker.exists()  # the sleeping calls were ended, not left to finish
    assert all(f.done() for f in futs)
    after = pid_of_a_worker()
    assert after != before  # a new pool


@pytest.mark.slow
@pytest.mark.timed
@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads the workers' state in /proc")
def test_an_error_in_a_streamed_round_on_loky_ends_its_workers_and_returns(tmp_path):
    """An error here while loky's queue still holds a design's runs (a band run's record that
    cannot be stored) ends the pool's workers within seconds and raises: loky_executor
    terminates them, and stream_round leaves the pending futures to it (``cancel_on_error``
    False, as the run's rounds on loky pass it). Cancelled first, they broke loky's shutdown:
    its manager thread died on the cancelled futures and left both workers running on. And no
    thread prints a traceback: loky's manager, once it has killed the workers, dies on a
    KeyError of its own, which loky_executor keeps quiet."""
    import os
    import time

    from explorer.pipeline.executors import loky_executor

    study = explorer.load_study(write(tmp_path, TWO.replace("samples = 2", "samples = 32")))
    tests = resolve_tests(study)
    tasks = build_tasks(study, explorer.run_study(study).ranked, tests, 2)

    def full(*a, **kw):
        raise RuntimeError("the disk is full")

    pids, died = set(), []
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(controllers, "_store_band", full)
        mp.setattr(
            threading,
            "excepthook",
            lambda args: died.append((getattr(args.thread, "name", None), args.exc_type)),
        )
        with pytest.raises(RuntimeError, match="the disk is full"):
            with ExitStack() as stack:

                def executor():
                    ex = stack.enter_context(loky_executor(2))
                    # two calls that each hold a worker for 2 s (longer than the two workers start apart): one on each
                    pids.update(f.result() for f in [ex.submit(_pid_after, 2.0) for _ in range(2)])
                    return ex

                stream_round(
                    study,
                    tasks,
                    tests,
                    study_requirements(study, tests),
                    Cache(tmp_path / "c"),
                    executor,
                    progress=False,
                    cancel_on_error=False,
                )
    assert len(pids) == 2 and os.getpid() not in pids
    deadline = time.monotonic() + 10
    while any(_alive(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(_alive(p) for p in pids), "a loky worker runs on after the round's error"
    assert died == []  # no thread died printing a traceback over the error (loky's manager did)


def _pid_after(seconds):
    import os
    import time

    time.sleep(seconds)
    return os.getpid()


def _sleep_then_touch(seconds, path):
    import time
    from pathlib import Path

    time.sleep(seconds)
    Path(path).write_text("ran")
