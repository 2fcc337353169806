"""The threshold (dead band) of each confirmed design: the smallest step its position loop
resolves within the hold of the step tests, by the bisection of
:func:`explorer.physics.transient.resolution.threshold` (about 9 short runs a design), cached like the
simulations (``cache/thresholds/<key>.json``, a content-hash key of the design, the bisection's
settings and the model's code).
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass

from explorer.core.io import write_text_atomic
from explorer.physics.transient.resolution import threshold
from explorer.pipeline.tasks import task_key

__all__ = ["ThresholdRun", "design_thresholds"]


@dataclass(frozen=True)
class ThresholdRun:
    """What a threshold depends on beyond the design: the time allowed [s] (the study's hold) and
    the fraction of the step the spool must reach (0.5: it has responded, the sense of ISO 10770-1's
    threshold, "the smallest change of input that produces a change of output"; the default of
    :func:`explorer.physics.transient.resolution.threshold`)."""

    within: float = 20e-3
    fraction: float = 0.5

    kind = "threshold"


def design_thresholds(tasks, cache, version: str, within: float) -> dict:
    """rank -> ``{"threshold_um", "threshold_lower_um", "threshold_runs"}`` for every design of
    ``tasks`` (read from ``cache`` when stored, else computed here and stored). A failed
    bisection gives NaN with its message, never an exception."""
    out: dict = {}
    spec = ThresholdRun(within=within)
    for t in tasks:
        if t.rank in out:
            continue
        key = task_key(t.system, spec, version)
        path = cache.dir / "thresholds" / f"{key}.json"
        try:
            rec = json.loads(path.read_text())
        except (OSError, ValueError):
            rec = None
        if rec is None:
            t0 = time.perf_counter()
            try:
                rec = {
                    "success": True,
                    "message": "",
                    "metrics": threshold(t.system, within=within, fraction=spec.fraction),
                }
            except Exception as exc:  # a failed run is data, as for the simulations
                rec = {
                    "success": False,
                    "message": f"{type(exc).__name__}: {exc}",
                    "metrics": {"threshold_um": math.nan},
                }
            rec.update(
                wall_s=time.perf_counter() - t0, rank=t.rank, test="threshold", design=t.system.bender.name
            )
            path.parent.mkdir(parents=True, exist_ok=True)
            write_text_atomic(path, json.dumps(rec, indent=1, default=str, allow_nan=True))
        out[t.rank] = rec.get("metrics", {})
    return out
