"""Ctrl-C that numba does not swallow.

Python runs a signal's handler at the next bytecode it executes. During a long compiled call (a
full-model simulation: tens of milliseconds to a second), the next bytecode is numba's own
``_numba_unpickle``, called from compiled code to box the arrays the call returns; the
KeyboardInterrupt raised there is lost and the run carries on. So a Ctrl-C that lands during a
simulation run in this process (``--backend serial``, or the datasheet the pool run makes here
while the workers run the bands) was ignored.

:func:`install` (called by the command line, in the main thread) wraps the SIGINT handler so that
it also records the signal; :func:`check` raises KeyboardInterrupt when one was recorded and is
called after every compiled integration (:func:`explorer.physics.transient.system.simulate`).
Without :func:`install` (the Python API) nothing changes.
"""

from __future__ import annotations

import signal
import threading

__all__ = ["install", "check", "pending", "forget"]

_received = threading.Event()


def install() -> None:
    """Record SIGINT before its handler runs (main thread only; a no-op elsewhere). Forgets a
    SIGINT recorded before (``explorer.cli.commands`` called again in the same process)."""
    if threading.current_thread() is not threading.main_thread():
        return
    _received.clear()
    previous = signal.getsignal(signal.SIGINT)
    if previous in (signal.SIG_IGN, None) or getattr(previous, "_explorer_records", False):
        return  # ignored on purpose (a background job), or installed already

    def handler(signum, frame):
        _received.set()
        if callable(previous):
            previous(signum, frame)
        raise KeyboardInterrupt

    handler._explorer_records = True
    signal.signal(signal.SIGINT, handler)


def forget() -> None:
    """Forget a recorded SIGINT (once the interrupt has been handled)."""
    _received.clear()


def pending() -> bool:
    """Whether a SIGINT was recorded."""
    return _received.is_set()


def check() -> None:
    """Raise KeyboardInterrupt if a SIGINT was recorded (one a compiled call may have swallowed)."""
    if _received.is_set():
        raise KeyboardInterrupt
