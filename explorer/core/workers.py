"""Worker processes die with the run that started them.

A loky worker is a child of the run's process. When the run is killed with SIGKILL it gets no
chance to shut its pool down: the workers (and, through the pipe they hold, loky's resource
tracker) used to live on for minutes with the dead run's stdout open, so a caller reading the
run's output blocked.

The pool is started with :func:`die_with_parent` as its initializer (:func:`loky_kwargs`). It
records the worker's parent pid (and the run's pid, passed by the run: if the run died before
the worker started, the worker exits at once) and starts a daemon thread that polls ``os.getppid()`` and
the run every :data:`POLL_S` seconds; when the parent has gone (the worker is re-parented to init
or to a sub-reaper, so the pid changes) or the run has exited (a zombie counts as exited: a
worker that started in the moment between the run's death and its reaping has init as its
parent from the start) the thread ends the worker with ``os._exit``. The resource
tracker then sees its pipe close and exits by itself.

Why a thread and not ``prctl(PR_SET_PDEATHSIG)``: Linux sends the death signal when the
*thread* that forked the worker exits, not the process; loky starts workers from whichever
thread first submits work (here a pre-warming thread that ends at once) and from its manager
thread, so the signal would kill healthy workers of a live run. The thread works on every
POSIX system. It needs the GIL: the full model's compiled calls (the integrator
:func:`explorer.physics.transient.solver.rodas4` and the auxiliary history of
:mod:`explorer.physics.transient.system`) release it (numba's ``nogil``), so that a worker
inside one of them still notices the death within :data:`POLL_S`; other compiled code holds
it for the length of its call.
"""

from __future__ import annotations

import os
import threading

__all__ = ["die_with_parent", "loky_kwargs", "POLL_S"]

#: seconds between two looks at the parent pid (the issue asks for "gone 5 s later")
POLL_S = 0.25

_started = False


def _alive(pid: int) -> bool:
    """Whether process ``pid`` runs. A zombie (killed, not yet reaped by its parent) has exited:
    ``os.kill(pid, 0)`` still finds it, so where there is a /proc its state is read too."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii", errors="replace") as f:
            state = f.read().rsplit(")", 1)[1].split()[0]
    except FileNotFoundError:
        return not os.path.exists("/proc/self/stat")  # gone since, where /proc exists
    except (OSError, IndexError):
        return True  # no /proc to ask: os.kill found it
    return state not in ("Z", "X")


def _watch(parent: int, run_pid: int | None) -> None:
    """Poll every POLL_S s: end this worker when its parent changes or the run has exited."""
    stop = threading.Event()
    while not stop.wait(POLL_S):
        if os.getppid() != parent or (run_pid is not None and not _alive(run_pid)):
            os._exit(1)  # the run is gone: nobody will read this worker's results


def die_with_parent(run_pid: int | None = None) -> None:
    """Initializer of a worker process: exit when the process that started it dies.

    ``run_pid`` is the pid of the run that starts the pool; when the worker's parent is not
    that process and that process no longer exists, the run died before this worker started.
    """
    global _started
    if _started:
        return
    _started = True
    parent = os.getppid()
    if run_pid is not None and parent != run_pid and not _alive(run_pid):
        os._exit(1)
    # the run is watched too, not only the parent: a worker whose parent is already init when it
    # starts (the run killed, not yet reaped) exits above where /proc shows the zombie, and here
    # once the run is reaped where there is no /proc, or in the instant before the run shows as one
    threading.Thread(target=_watch, args=(parent, run_pid), name="explorer-parent-watch", daemon=True).start()


def loky_kwargs() -> dict:
    """Keyword arguments for ``joblib.Parallel(backend="loky", ...)``: every pool of a run is
    started with the same ones (this process's pid), so that joblib reuses one executor
    instead of restarting it."""
    return {"initializer": die_with_parent, "initargs": (os.getpid(),)}
