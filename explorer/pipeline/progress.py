"""Progress bars on a terminal: the confirmation's simulations, the tuning, the bands and the
datasheet, each its own bar on stderr (tqdm: it keeps concurrent bars apart, as the run's
background and this process both draw theirs at once, and redraws at most a few times a second).

Silent when stderr is not a terminal, in CI, or with ``enabled=False`` (``explorer run
--quiet``, the API's ``progress=False``); the stage lines of the run (``RunContext.say``) are
printed either way. A bar is left off the screen when it closes: the stage lines and the
timings keep the record.
"""

from __future__ import annotations

import os
import sys
import time

__all__ = ["Progress", "bars_wanted"]


def bars_wanted(enabled: bool | None) -> bool:
    """Whether to draw bars: ``enabled`` when given, else when stderr is a terminal, not in CI."""
    if enabled is not None:
        return bool(enabled)
    return bool(getattr(sys.stderr, "isatty", lambda: False)()) and not os.environ.get("CI")


class Progress:
    """One bar: ``total`` items of ``label`` (``unit`` each), advanced by :meth:`step`."""

    def __init__(
        self, total: int, enabled: bool | None = None, *, label: str = "simulations", unit: str = "run"
    ):
        self.total, self.done, self.t0 = total, 0, time.perf_counter()
        self.enabled = bars_wanted(enabled) and total > 0
        self._bar = None
        if self.enabled:
            from tqdm import tqdm  # deferred: only a terminal draws bars

            tqdm.monitor_interval = 0  # no monitor thread: a run's threads are its own
            self._bar = tqdm(
                total=total,
                desc=label,
                unit=unit,
                file=sys.stderr,
                leave=False,
                dynamic_ncols=True,
                mininterval=0.25,
            )

    def step(self, n: int = 1) -> None:
        self.done += n
        if self._bar is not None and n:
            self._bar.update(n)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc) -> bool:
        self.close()
        return False
