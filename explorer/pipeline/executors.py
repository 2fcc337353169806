"""Where the simulations run: in this process, in joblib's loky process pool, or on a dask
cluster; results are stored in the cache as each one arrives. A failed simulation is a record
with ``success`` False: the batch goes on.
"""

from __future__ import annotations

import os
import tempfile
import threading
from contextlib import closing, contextmanager, nullcontext
from pathlib import Path

import numpy as np
from filelock import FileLock
from joblib import Parallel, delayed, parallel_config

from explorer.analysis.control.bands import run_record
from explorer.core.errors import ExplorerError, StudyError
from explorer.core.io import write_bytes_atomic
from explorer.core.workers import loky_kwargs  # every loky pool: workers exit when the run dies
from explorer.physics.transient import StepTest, simulate
from explorer.physics.transient.paper import paper_system
from explorer.pipeline.cache import Cache
from explorer.pipeline.progress import Progress
from explorer.pipeline.scheduling import Background, stoppable_batches
from explorer.pipeline.tasks import Task, simulate_task

__all__ = [
    "run_tasks",
    "runs_in_process",
    "band_one",
    "warm_worker",
    "prewarm",
    "pool_map",
    "loky_executor",
    "NoExecutor",
    "dask_session",
    "dask_calls",
    "dask_executor",
    "DASK_STREAM_CHUNK",
    "pool_calls",
    "run_session",
]


def _run_one(task: Task, hist_dir: Path | None = None):
    """Run one task where it is scheduled. With ``hist_dir`` (a directory this process can write:
    every local backend) the time history is written here, atomically, and only the metrics
    travel back; without it (a remote cluster) the history travels back as bytes."""
    rec = simulate_task(task.system, task.test)
    if hist_dir is not None and rec.get("history") is not None:
        write_bytes_atomic(Path(hist_dir) / f"{task.key}.npz", rec.pop("history"))
        rec["history_file"] = f"histories/{task.key}.npz"
    return task.key, rec


def band_one(system, test) -> dict:
    """One run of a band (:func:`explorer.analysis.control.bands.run_record`) as a JSON-ready record, where it is
    scheduled (here, so that a worker imports the executors and the model, not the tuning)."""
    rec = run_record(system, test)
    env = rec.pop("X_envelope")
    rec["metrics"] = {
        k: (
            float(v)
            if isinstance(v, (int, float, np.floating, np.integer)) and not isinstance(v, bool)
            else v
        )
        for k, v in rec["metrics"].items()
    }
    rec["envelope"] = None if env is None else [env[0].tolist(), env[1].tolist()]
    return rec


def run_tasks(
    tasks: list[Task],
    cache: Cache,
    *,
    backend: str = "loky",
    jobs: int = 2,
    scheduler: str | None = None,
    progress: bool | None = None,
    min_parallel: int = 0,
    stop: threading.Event | None = None,
    label: str = "simulations",
) -> dict:
    """Run the tasks not in the cache, storing each result as it arrives; return key -> record.

    backend: "serial" (in this process), "loky" (joblib's process pool, ``jobs`` workers) or
    "dask" (joblib's dask backend on a dask.distributed cluster: ``scheduler`` address, or a
    LocalCluster of ``jobs`` single-threaded workers when none is given; the run's own client
    inside :func:`dask_session`). Under "loky", fewer than ``min_parallel`` tasks to run go
    serial (results are identical either way). ``stop`` (a threading.Event): once set, no
    further task is started (on loky and dask, no further batch of
    :data:`~explorer.pipeline.scheduling.STOP_CHUNK`); those finished are stored and returned.
    ``progress``: a bar named ``label`` on a terminal.
    """
    todo, results = _split_cached(tasks, cache)
    bar = Progress(len(tasks), progress, label=label)
    bar.step(sum(1 for t in tasks if t.key in results))
    meta = {t.key: task_meta(t) for t in todo}

    def store(key, rec):
        results[key] = cache.put(key, rec, meta[key])
        bar.step()

    try:
        if not todo:
            pass
        elif runs_in_process(backend, jobs, len(todo), min_parallel):
            for t in todo:
                if stop is not None and stop.is_set():
                    break
                store(*_run_one(t, cache.hist))
        elif backend in ("loky", "dask"):
            # a local pool shares this file system; a remote cluster returns the histories
            hist = None if backend == "dask" and scheduler else cache.hist
            with run_session(backend, jobs, scheduler):  # dask: the batches on one client
                for part in stoppable_batches(todo, stop):  # each result stored as it arrives
                    calls = (delayed(_run_one)(t, hist) for t in part)
                    with pool_calls(calls, backend, jobs, scheduler, ordered=False) as outs:
                        for key, rec in outs:
                            store(key, rec)
        else:
            raise StudyError(f"unknown backend {backend!r}; choose 'serial', 'loky' or 'dask'")
    finally:
        bar.close()
    return results


def task_meta(task: Task) -> dict:
    """What a simulation's cache record says of its task, beside the result: the design's rank,
    the test's label and the bender."""
    return {"rank": task.rank, "test": task.label, "design": task.system.bender.name}


def _split_cached(tasks: list[Task], cache: Cache) -> tuple[list[Task], dict]:
    """(the distinct tasks still to run, key -> record of those in the cache)."""
    todo, results, seen = [], {}, set()
    for t in tasks:
        rec = cache.get(t.key)
        if rec is not None:
            results[t.key] = rec
        elif t.key not in seen:
            todo.append(t)
            seen.add(t.key)
    return todo, results


def runs_in_process(backend: str, jobs: int, n_todo: int, min_parallel: int) -> bool:
    """Whether ``n_todo`` simulations run in this process: the serial backend, one job, or fewer
    than ``min_parallel`` of them under loky (starting workers would cost more)."""
    return backend == "serial" or (backend == "loky" and (jobs < 2 or n_todo < min_parallel))


class _DaskSession:
    """The run's dask client, opened on first use (a rerun that finds everything in the cache
    starts no cluster) and closed with the session."""

    def __init__(self, jobs: int, scheduler: str | None):
        self.jobs, self.scheduler = jobs, scheduler
        self.client = self.cluster = None
        self.closed = False
        self.lock = threading.Lock()

    def get(self):
        with self.lock:
            if self.closed:  # a late caller (a background past its stop) opens nothing more
                raise ExplorerError("the run's dask client is closed")
            if self.client is None:
                self.client, self.cluster = _open_dask(self.jobs, self.scheduler)
            return self.client

    def close(self) -> None:
        with self.lock:
            self.closed = True
            client, cluster, self.client, self.cluster = self.client, self.cluster, None, None
            _close_dask(client, cluster)


#: the sessions open (:func:`dask_session`), innermost last: one list for the process, as a run
#: is one per process (``explorer serve`` runs each job in a process of its own)
_SESSIONS: list[_DaskSession] = []


def _session(jobs: int, scheduler: str | None) -> _DaskSession | None:
    """The open session for this scheduler and as many jobs, if any."""
    for session in reversed(_SESSIONS):
        if (session.scheduler, session.jobs) == (scheduler, jobs):
            return session
    return None


@contextmanager
def dask_session(jobs: int, scheduler: str | None):
    """One dask client for a whole run: every dask call inside the ``with`` block, in any thread
    (the tests, the tunings, the band runs, a datasheet's rounds), uses it, so that a
    LocalCluster of ``jobs`` single-threaded workers starts once per run, not once per call
    (spawning two workers and loading the model in them costs seconds each time), and a named
    ``scheduler`` is connected to once. The client opens on first use; its workers and what they
    have loaded stay until the block ends. Inside a session for the same cluster, it is that one."""
    outer = _session(jobs, scheduler)
    if outer is not None:
        yield outer
        return
    session = _DaskSession(jobs, scheduler)
    _SESSIONS.append(session)
    try:
        yield session
    finally:
        _SESSIONS.remove(session)
        session.close()


def _open_dask(jobs: int, scheduler: str | None):
    """(client, cluster): a client of ``scheduler``, or of a new LocalCluster (then ``cluster``)."""
    from dask.distributed import (  # deferred: dask is heavy and only this backend needs it
        Client,
        LocalCluster,
    )

    if scheduler:
        try:
            return Client(scheduler, timeout="15s", set_as_default=False), None
        except (OSError, TimeoutError) as exc:
            raise ExplorerError(f"cannot reach the dask scheduler at {scheduler}: {exc}") from None
    cluster = LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True, dashboard_address=None)
    return Client(cluster, set_as_default=False), cluster


def _close_dask(client, cluster) -> None:
    try:
        if client is not None:
            client.close()
    finally:
        if cluster is not None:
            cluster.close()


@contextmanager
def _dask_client(jobs: int, scheduler: str | None):
    """The run's client (:func:`dask_session`) when it is for this scheduler and as many jobs,
    else one of its own for the call."""
    session = _session(jobs, scheduler)
    if session is not None:
        yield session.get()
        return
    client, cluster = _open_dask(jobs, scheduler)
    try:
        yield client
    finally:
        _close_dask(client, cluster)


@contextmanager
def dask_calls(calls, jobs: int, scheduler: str | None, *, ordered: bool = True):
    """An iterator of the results of ``calls`` (joblib ``delayed`` calls) on a dask cluster (the
    run's, or one for the block: :func:`_dask_client`), each as it arrives: in the order of
    ``calls`` (``ordered``) or as each is done. Each result is the same function of the same
    arguments as here. Leaving the ``with`` block (the last result read, a consumer that stops
    early, an error) ends joblib's iteration here and now, which cancels the calls not yet run;
    joblib's backend setting lasts only while the calls are handed to it."""
    with _dask_client(jobs, scheduler) as client:
        with parallel_config(backend="dask", client=client):
            results = Parallel(n_jobs=-1, return_as="generator" if ordered else "generator_unordered")(calls)
        with closing(results):
            yield results


#: runs per dask task in a streamed round (:func:`explorer.pipeline.controllers.stream_round`):
#: a task of the dask scheduler costs milliseconds of this process and of the workers, a large
#: share of a 20-40 ms run, and 8 runs (a fraction of a second) still leave the next design's
#: work to fill a worker the moment it is free
DASK_STREAM_CHUNK = 8


class _DaskSubmit:
    """A dask client as the executor :func:`explorer.pipeline.controllers.stream_round` submits
    to: ``submit(fn, *args)`` is a dask future of the call (never merged with an identical one:
    ``pure=False``), which has ``add_done_callback``, ``result`` and ``cancel``."""

    def __init__(self, client):
        self.client = client

    def submit(self, fn, *args):
        return self.client.submit(fn, *args, pure=False)


@contextmanager
def dask_executor(jobs: int, scheduler: str | None):
    """The run's dask client (:func:`dask_session`), or one for the block, as an executor: for
    work whose next calls depend on the results of earlier ones (a search round, streamed). The
    scheduler runs what was submitted first first, as loky's queue does."""
    with _dask_client(jobs, scheduler) as client:
        yield _DaskSubmit(client)


def run_session(backend: str, jobs: int, scheduler: str | None):
    """On dask, :func:`dask_session` (the run's client, or one for the block: a call's batches
    share it); on the other backends nothing to hold."""
    return dask_session(jobs, scheduler) if backend == "dask" else nullcontext()


def pool_calls(
    calls, backend: str, jobs: int, scheduler: str | None = None, *, ordered=True, batch_size="auto"
):
    """The results of ``calls`` (joblib ``delayed`` calls) on the run's pool, as a context
    manager yielding an iterator of them, each as it arrives: in the order of ``calls``
    (``ordered``) or as each is done. On dask :func:`dask_calls`; else joblib's loky pool of
    ``jobs`` workers (``batch_size``: joblib's, loky only). Each result is the same function of
    the same arguments as here."""
    if backend == "dask":
        return dask_calls(calls, jobs, scheduler, ordered=ordered)
    return nullcontext(
        Parallel(
            n_jobs=jobs,
            backend="loky",
            batch_size=batch_size,
            return_as="generator" if ordered else "generator_unordered",
            **loky_kwargs(),
        )(calls)
    )


def warm_worker() -> int:
    """Import the full model and load its compiled code (numba's cache) in a worker.

    One worker at a time (a file lock beside numba's cache): on an empty cache the first one
    compiles the integrator (about 5 s of one core) and writes it to the cache, the others then
    load it in a fraction of a second instead of compiling the same code at the same time on
    the cores the sweep needs."""
    folder = os.environ.get("NUMBA_CACHE_DIR") or tempfile.gettempdir()
    try:
        os.makedirs(folder, exist_ok=True)
        lock = FileLock(os.path.join(folder, "explorer-warm.lock"), timeout=120)
        lock.acquire()
    except OSError:  # no lock to be had: compile unlocked (warming is an optimisation only)
        lock = None
    try:
        simulate(paper_system(), StepTest(step=1e-4, hold_time=1e-4, zero_time=1e-4))
    finally:
        if lock is not None:
            lock.release()
    return os.getpid()


def pool_map(backend: str, jobs: int, scheduler: str | None = None):
    """A ``map(fn, *iterables)`` (a list, in order) on the run's loky pool or dask cluster
    (``scheduler``, or the run's LocalCluster), for work of this process that splits into
    independent calls (the search's surrogate fits, between rounds, while the pool is idle); the
    builtin ``map`` for the serial backend or one loky job (as the tunings and band runs). The
    results are those of ``map``: each call is the same function of the same arguments."""
    if backend == "serial" or (backend == "loky" and jobs < 2):
        return map

    def on_pool(fn, *iterables):
        args = list(zip(*iterables))
        if len(args) < 2:
            return [fn(*a) for a in args]
        with pool_calls((delayed(fn)(*a) for a in args), backend, jobs, scheduler) as results:
            return list(results)

    return on_pool


class NoExecutor(RuntimeError):
    """joblib does not expose its loky pool as an executor (another joblib than the one this was
    written against): the caller runs its work through joblib calls instead."""


@contextmanager
def loky_executor(jobs: int):
    """The run's loky pool as a ``concurrent.futures`` executor (``submit``, futures), for work
    whose next calls depend on the results of earlier ones (a search round: a design's runs
    once its tuning is known). It is the reusable pool every joblib call of the run shares,
    opened through a joblib call with the same arguments, so that neither restarts it; the
    workers and what they have loaded stay. Raises :class:`NoExecutor` when joblib does not
    expose it (its backend's ``_workers``, present in joblib 1.3 to 1.6). An exception out of the
    ``with`` block ends the workers (what they run cannot be cancelled) before it propagates."""
    with Parallel(n_jobs=jobs, backend="loky", **loky_kwargs()) as parallel:
        executor = getattr(getattr(parallel, "_backend", None), "_workers", None)
        if executor is None or not callable(getattr(executor, "submit", None)):
            raise NoExecutor("joblib's loky backend has no executor to submit to")
        try:
            yield executor
        except BaseException:
            # an error or Ctrl-C: stop the calls the workers have already taken (they cannot be
            # cancelled) by ending the workers, as joblib's own loop does when it is aborted, so
            # that nothing runs on, or writes, after the run has stopped; the next pool is new
            with _quiet_loky_manager():
                stop = getattr(executor, "terminate", None)
                if callable(stop):
                    stop(kill_workers=True)
                else:
                    # a fallback (joblib 1.6's executor has terminate, a shutdown that waits):
                    # wait for the manager thread, so that its exit is kept quiet too
                    executor.shutdown(wait=True, kill_workers=True)
            raise


@contextmanager
def _quiet_loky_manager():
    """While a loky pool is shut down with ``kill_workers``: its manager thread fails every
    pending call and kills the workers, then looks up one of the calls it has just dropped and
    dies on a KeyError (loky 3.6, joblib 1.6: ``add_call_item_to_queue``), printing a traceback
    over the user's "interrupted" line. The workers are gone by then; that one exception of
    that one thread is not printed. Every other thread's exception still is."""
    previous = threading.excepthook

    def hook(args):
        thread = getattr(args, "thread", None)
        if not (args.exc_type is KeyError and thread is not None and thread.name == "ExecutorManagerThread"):
            previous(args)

    threading.excepthook = hook
    try:
        yield
    finally:
        threading.excepthook = previous


def prewarm(backend: str, jobs: int) -> Background | None:
    """Start joblib's loky workers (:func:`warm_worker` in each) in a thread while the sweep runs
    here: the pool outlives the call and the simulations reuse it, so spawning and imports
    overlap the sweep. Wait for it with ``.first()`` (an Event, never ``Thread.join``); an
    error in a worker is raised there (the same simulation would fail the run's own work)."""
    if backend != "loky" or jobs < 2:
        return None

    def warm():
        return Parallel(n_jobs=jobs, backend="loky", batch_size=1, **loky_kwargs())(
            delayed(warm_worker)() for _ in range(jobs)
        )

    return Background(warm).start()
