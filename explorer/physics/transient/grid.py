"""Is a test's output grid fine enough, and small enough, before the full model runs?

The full model integrates with its own adaptive steps and samples the solution every
``[solver] output_step`` (dense output). The metrics are read from those samples, so a grid
too coarse for the test gives a silent wrong answer (``output_step = "1 s"`` reported a 50 Hz
phase lag of 3·10⁻¹³° and 0 % overshoot), and a grid too long for memory fails after minutes
(``--sine 1e-6`` asked for 3.6 TiB). :func:`check_output_grid` refuses both up front with the
value that would work.

Criteria:

* a sine needs at least :data:`SAMPLES_PER_PERIOD` = 50 samples a period (phase and amplitude
  to about 1 % of a period from the sampled crossings and peaks);
* a step needs at least :data:`SAMPLES_PER_RISE` = 20 samples in its rise time. The rise time
  (10-90 %) is not known before the run; its lower bound is the time to cover 80 % of the step
  at the fastest spool velocity, taken as 1.1 × ``[main_stage] max_velocity`` (the pilot stage is
  sized for that velocity, eq 30; the full model's largest velocity is within 3 % of it on the
  paper's design). The bound is conservative for small steps (whose rise is slower than
  velocity-limited): it may ask for a finer grid than needed, never for a too coarse one;
* at most :data:`MAX_SAMPLES` samples a test (each sample holds 23 channels, 352 bytes, and
  the metrics and tables need about three times that at their peak).
"""

from __future__ import annotations

import math

from explorer.core.errors import StudyError

__all__ = [
    "check_output_grid",
    "SAMPLES_PER_PERIOD",
    "SAMPLES_PER_RISE",
    "MAX_SAMPLES",
    "BYTES_PER_SAMPLE",
    "VELOCITY_MARGIN",
]

SAMPLES_PER_PERIOD = 50
SAMPLES_PER_RISE = 20
#: 2·10⁶ samples are 20 s of the default 10 µs grid: every test this tool defines is far shorter
MAX_SAMPLES = 2_000_000
#: stored bytes per output sample (23 float64 channels and the time) times 3 for the peak
BYTES_PER_SAMPLE = 3 * 24 * 8
#: the spool's largest velocity relative to the design velocity (see the module docstring)
VELOCITY_MARGIN = 1.1


def _ms(t: float) -> str:
    if t >= 1.0:
        return f"{t:.3g} s"
    return f"{t * 1e3:.3g} ms" if t >= 1e-4 else f"{t * 1e6:.3g} µs"


def _gib(n: float) -> str:
    return f"{n * BYTES_PER_SAMPLE / 2**30:.3g} GiB"


def check_output_grid(test, output_step: float, max_velocity: float, where: str = "") -> None:
    """Refuse a test whose output grid is too coarse or too long; StudyError naming ``where``,
    the value and the value that would work.

    Parameters
    ----------
    test : StepTest or SineTest (or any test with ``duration()``; others are checked for length only)
    output_step : float
        ``[solver] output_step`` [s].
    max_velocity : float
        ``[main_stage] max_velocity`` [m/s] (the step's rise-time bound).
    """
    pre = f"{where}: " if where else ""
    dt = float(output_step)
    if not (math.isfinite(dt) and dt > 0):
        raise StudyError(f"{pre}[solver] output_step {dt!r} s must be a finite time > 0")
    kind = type(test).__name__
    finest = math.inf
    if kind == "SineTest":
        f = float(test.frequency)
        if not (math.isfinite(f) and f > 0):
            raise StudyError(f"{pre}sine frequency {f!r} Hz must be finite and > 0")
        need = 1.0 / (SAMPLES_PER_PERIOD * f)
        if dt > need * (1 + 1e-9):
            raise StudyError(
                f"{pre}[solver] output_step = {_ms(dt)} gives {1.0 / (f * dt):.3g} samples a period "
                f"of the {f:g} Hz sine; at least {SAMPLES_PER_PERIOD} are needed: "
                f"output_step <= {_ms(need)}"
            )
        finest = need
    elif kind == "StepTest":
        step = abs(float(test.step))
        v = float(max_velocity) * VELOCITY_MARGIN
        if step > 0 and math.isfinite(step) and v > 0 and math.isfinite(v):
            rise = 0.8 * step / v
            need = rise / SAMPLES_PER_RISE
            if dt > need * (1 + 1e-9):
                raise StudyError(
                    f"{pre}[solver] output_step = {_ms(dt)} gives {rise / dt:.3g} samples in the "
                    f"shortest possible rise of the {step * 1e3:g} mm step ({_ms(rise)} at "
                    f"{v:g} m/s); at least {SAMPLES_PER_RISE} are needed: output_step <= {_ms(need)}"
                )
            finest = need
    duration = test.duration() if callable(test.duration) else test.duration
    duration = float(duration)
    if not math.isfinite(duration) or duration <= 0:
        raise StudyError(f"{pre}the {kind} lasts {duration!r} s; it must be a finite time > 0")
    n = duration / dt
    if n > MAX_SAMPLES:
        coarsest = duration / MAX_SAMPLES
        fix = (
            f"set output_step between {_ms(coarsest)} and {_ms(finest)}"
            if math.isfinite(finest)
            else f"set output_step >= {_ms(coarsest)}"
        )
        if coarsest > finest:
            fix = "no grid fine enough for this test fits: shorten the test"
        raise StudyError(
            f"{pre}the {kind} lasts {duration:.4g} s: {n:.3g} samples of {_ms(dt)} would need about "
            f"{_gib(n)} (at most {MAX_SAMPLES:.0e} samples); {fix}"
        )
