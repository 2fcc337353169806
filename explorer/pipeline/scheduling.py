"""How the run's work is scheduled: one design for every backend.

The run has one pool of workers (loky or dask, or none: serial) and at most one stream of work
beside this process, a :class:`Background` of two calls: the confirmation's simulations, then the
bands of the same designs over the unknowns. While it holds the pool, this process runs what
needs no pool (the optimiser, the optimum's own runs and band, the thresholds, the datasheet,
serially); when the run's simulations do not call for the pool, the same two calls run here,
first, in the same order. Two rules keep it safe, and :mod:`explorer.pipeline.run` follows them:

* only the background writes the cache records of the calls it was given, and this process
  reads them only after waiting for the call that wrote them (:meth:`Background.first`,
  :meth:`Background.second`); the records are content-keyed and written atomically, so a record
  the two sides both compute (a rerun, a shared design) is the same bytes either way;
* this process never starts a pool while the background holds one: work here is serial until
  :meth:`Background.second` has returned.

The closed loop's rounds come before the background, and use the pool from this process:
a round is streamed (:func:`explorer.pipeline.controllers.stream_round`, through
:func:`explorer.pipeline.executors.loky_executor` or
:func:`explorer.pipeline.executors.dask_executor`; on dask a design's tests and band runs go
:data:`~explorer.pipeline.executors.DASK_STREAM_CHUNK` to a task); on either, the
surrogate's fits between rounds are mapped on the pool
(:func:`explorer.pipeline.executors.pool_map`); nothing else holds the pool then. A dask run
has one client throughout (:func:`explorer.pipeline.executors.dask_session`): its LocalCluster
starts once, on first use, and ends after the background.

Ctrl-C sets the run's stop event: the background starts no further batch of
:data:`STOP_CHUNK` simulations (aborting a joblib batch from another thread races its callbacks,
which print tracebacks), and the run waits for the batch in flight.
"""

from __future__ import annotations

import threading

__all__ = ["Background", "STOP_CHUNK", "stoppable_batches"]

#: simulations per joblib batch of work that a stop event can end (Ctrl-C): the batch in flight
#: ends normally (a second or two of the pool's time), the next one is not started; aborting
#: a joblib batch from another thread races its own callbacks, which print tracebacks
STOP_CHUNK = 128


def stoppable_batches(items: list, stop: threading.Event | None):
    """``items`` in batches of :data:`STOP_CHUNK` while ``stop`` is not set (all at once without
    a stop event): one joblib call per batch, so that a stop ends the work between two calls."""
    step = STOP_CHUNK if stop is not None else max(1, len(items))
    for i in range(0, len(items), step):
        if stop is not None and stop.is_set():
            return
        yield items[i : i + step]


class Background:
    """Two calls run one after the other, in a thread (:meth:`start`) or here (:meth:`run_here`;
    the second by default returns ``{}``):
    ``first()`` waits for the first one's value (the second one may still be running),
    ``second()`` for the second one's. An
    exception in either is raised by the call that waits for it (one in the first skips the
    second). :meth:`cancel` sets :attr:`stop`, which the calls may be given to stop early;
    once it is set the second call does not start.

    Every wait is on an Event, never ``Thread.join()``: a join that Ctrl-C interrupts in
    Python 3.11 leaves the thread marked as stopped while it still runs (CPython gh-90882), and
    the cancel that follows would then not wait for it."""

    def __init__(self, first, second=dict, stop: threading.Event | None = None):
        self._calls = (first, second)
        self.stop = stop if stop is not None else threading.Event()
        self._box: dict = {}
        self._first_done = threading.Event()
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._run, name="explorer-background", daemon=True)

    def _run(self):
        try:
            for i, call in enumerate(self._calls):
                if i == 1 and self.stop.is_set():  # cancelled after the first call
                    self._box[1] = {}
                    return
                try:
                    self._box[i] = call()
                except BaseException as exc:  # re-raised in the waiting thread
                    self._box[f"error{i}"] = exc
                    return
                finally:
                    if i == 0:
                        self._first_done.set()
        finally:
            self._first_done.set()
            self._done.set()

    def start(self) -> Background:
        self._thread.start()
        return self

    def run_here(self) -> Background:
        """Run both calls now, in this thread (the waits then return at once)."""
        self._run()
        return self

    @property
    def done(self) -> bool:
        """Both calls have ended."""
        return self._done.is_set()

    def first(self):
        self._first_done.wait()
        if "error0" in self._box:
            self._done.wait()
            raise self._box["error0"]
        return self._box[0]

    def cancel(self, timeout: float | None = 30.0) -> None:
        """Set :attr:`stop` (the calls given it start nothing more) and wait up to ``timeout`` s
        (None: until they end)."""
        self.stop.set()
        self._done.wait(timeout)

    def second(self):
        self._done.wait()
        for key in ("error0", "error1"):
            if key in self._box:
                raise self._box[key]
        return self._box[1]
