"""Test signals of the full model: step, sine and any demand function X_ref(t) [m].

Each test knows its duration [s], the times where the demand is discontinuous (the
integrator restarts there) and how to pack itself into the float array the compiled
right-hand side reads (:func:`explorer.physics.transient.model.demand`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from explorer.core.errors import StudyError
from explorer.core.units import parse_quantity
from explorer.physics.transient.model import DEM_LINEAR, DEM_SINE, DEM_STEPS

__all__ = ["StepTest", "SineTest", "DemandTest", "as_test"]


def _si_fields(test, units: dict) -> None:
    """Fields of a (frozen) test given as strings with units ("0.5 mm", "20 ms", "50 Hz") set to
    SI floats, the others checked to be numbers: a wrong value is refused here, at
    construction, as one StudyError naming the test's field (never later, inside the solver)."""
    cls = type(test).__name__
    for name, unit in units.items():
        value = getattr(test, name)
        if isinstance(value, str):
            v = parse_quantity(value, unit, f"{cls}.{name}")
        elif unit == "count":
            if (
                isinstance(value, bool)
                or not isinstance(value, (int, float, np.integer, np.floating))
                or not float(value).is_integer()
            ):
                raise StudyError(f"{cls}.{name}: {value!r} is not a whole number")
            object.__setattr__(test, name, int(value))
            continue
        else:
            try:
                v = float(value)
            except (TypeError, ValueError):
                raise StudyError(
                    f"{cls}.{name}: {value!r} is not a number [{unit}] or a quantity "
                    f'string such as "{"0.5 mm" if unit == "m" else "20 ms" if unit == "s" else "50 Hz"}"'
                ) from None
            if not math.isfinite(v):
                raise StudyError(f"{cls}.{name}: {value!r} is not finite")
        object.__setattr__(test, name, v)


@dataclass(frozen=True)
class StepTest:
    """Step of the spool position demand 0 -> ``step`` -> 0, ``repeats`` times (the paper's
    step tests are "repeated over time", its Figure 9).

    step [m]; t_start [s]: time of the first rising edge; hold_time [s]: time at the set
    point; zero_time [s]: time at 0 after each return. Duration
    t_start + repeats*(hold_time + zero_time); the default is three 40 ms cycles of a 1 mm
    step. The step metrics are those of the last repeat, with the first (virgin) repeat's as
    ``<metric>_first`` and the worst over the repeats as ``<metric>_worst``
    (:func:`explorer.physics.transient.metrics.step_metrics`). Three repeats: the hysteresis state
    after two cycles is within 0.4 ms of rise time of its limit on the paper's design (0.3 mm
    step: 10.9 ms virgin, 5.8 ms second, 5.4 ms third repeat).
    """

    step: float = 1e-3
    hold_time: float = 20e-3
    zero_time: float = 20e-3
    repeats: int = 3
    t_start: float = 0.0

    kind = "step"

    def __post_init__(self):
        _si_fields(
            self, {"step": "m", "hold_time": "s", "zero_time": "s", "repeats": "count", "t_start": "s"}
        )
        if self.hold_time <= 0 or self.zero_time <= 0 or self.t_start < 0 or self.repeats < 1:
            raise ValueError("StepTest needs hold_time > 0, zero_time > 0, t_start >= 0 and repeats >= 1")

    @property
    def duration(self) -> float:
        return self.t_start + self.repeats * (self.hold_time + self.zero_time)

    def edges(self) -> list[tuple[float, float, float]]:
        """(t_rise, t_fall, t_end_of_zero) of each repeat [s]."""
        out = []
        t = self.t_start
        for _ in range(self.repeats):
            out.append((t, t + self.hold_time, t + self.hold_time + self.zero_time))
            t += self.hold_time + self.zero_time
        return out

    @property
    def breaks(self) -> np.ndarray:
        return np.array([b for e in self.edges() for b in e[:2]], dtype=float)

    def pack(self) -> np.ndarray:
        times = [0.0]
        values = [0.0]
        for rise, fall, _ in self.edges():
            times += [rise, fall]
            values += [self.step, 0.0]
        if times[1] == 0.0:  # rising edge at t = 0
            times = times[1:]
            values = values[1:]
        n = len(times)
        return np.array([DEM_STEPS, n, 0.0, 0.0, *times, *values], dtype=float)

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        out = np.zeros_like(t)
        for rise, fall, _ in self.edges():
            out = np.where((t >= rise) & (t < fall), self.step, out)
        return out


@dataclass(frozen=True)
class SineTest:
    """Sine demand X_ref = amplitude*sin(2 pi f (t - t_start)) [m] after t_start, then a
    return to zero and a null hold.

    frequency [Hz]; amplitude [m]; cycles: whole cycles analysed; settling_cycles: cycles
    run first and discarded by the metrics; null_time [s]: time at X_ref = 0 after the last
    cycle (the sine ends at a whole cycle, where it is 0), over whose end the null leakage
    after motion is measured (0: no null hold). Duration
    t_start + (settling_cycles + cycles)/f + null_time.
    """

    frequency: float = 50.0
    amplitude: float = 1e-3
    cycles: int = 3
    settling_cycles: int = 2
    t_start: float = 0.0
    null_time: float = 20e-3

    kind = "sine"

    def __post_init__(self):
        _si_fields(
            self,
            {
                "frequency": "Hz",
                "amplitude": "m",
                "cycles": "count",
                "settling_cycles": "count",
                "t_start": "s",
                "null_time": "s",
            },
        )
        if self.frequency <= 0 or self.cycles < 1 or self.settling_cycles < 0 or self.null_time < 0:
            raise ValueError(
                "SineTest needs frequency > 0, cycles >= 1, settling_cycles >= 0 and null_time >= 0"
            )

    @property
    def period(self) -> float:
        return 1.0 / self.frequency

    @property
    def sine_end(self) -> float:
        """End of the last sine cycle [s]: the start of the null hold."""
        return self.t_start + (self.settling_cycles + self.cycles) * self.period

    @property
    def duration(self) -> float:
        return self.sine_end + self.null_time

    @property
    def breaks(self) -> np.ndarray:
        out = [self.t_start] if self.t_start > 0 else []
        if self.null_time > 0:
            out.append(self.sine_end)
        return np.array(out, dtype=float)

    def pack(self) -> np.ndarray:
        return np.array(
            [DEM_SINE, self.amplitude, self.frequency, 0.0, self.t_start, self.sine_end], dtype=float
        )

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        on = (t > self.t_start) & (t < self.sine_end)
        return np.where(on, self.amplitude * np.sin(2 * math.pi * self.frequency * (t - self.t_start)), 0.0)


@dataclass(frozen=True)
class DemandTest:
    """Any demand function ``demand(t) -> X_ref [m]`` over ``duration`` [s].

    The function is sampled every ``sample_step`` [s] and interpolated linearly; list in
    ``breaks`` [s] the times where it jumps (the samples then bracket each jump and the
    integrator restarts there).
    """

    demand: Callable
    duration: float
    breaks: tuple = ()
    sample_step: float = 5e-6

    kind = "demand"

    def pack(self) -> np.ndarray:
        n = max(int(math.ceil(self.duration / self.sample_step)), 1)
        t = np.linspace(0.0, self.duration, n + 1)
        eps = 1e-12
        extra = []
        for b in self.breaks:
            extra += [b - eps, b]
        t = np.unique(np.r_[t, extra])
        t = t[(t >= 0) & (t <= self.duration)]
        x = np.array([float(self.demand(ti)) for ti in t])
        return np.array([DEM_LINEAR, t.size, 0.0, 0.0, *t, *x], dtype=float)

    def __call__(self, t):
        return np.vectorize(lambda s: float(self.demand(s)))(t)


def as_test(test):
    """A StepTest/SineTest/DemandTest as is; a callable with a ``duration`` attribute as a
    DemandTest."""
    if isinstance(test, (StepTest, SineTest, DemandTest)):
        return test
    if callable(test) and hasattr(test, "duration"):
        return DemandTest(test, float(test.duration), tuple(getattr(test, "breaks", ())))
    raise TypeError(
        f"test must be StepTest, SineTest, DemandTest or a callable with a duration, not {test!r}"
    )
