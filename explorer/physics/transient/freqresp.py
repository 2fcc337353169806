"""Frequency-response bench of the full model, in the manner of ISO 10770-1 (sinusoidal demand
of fixed amplitude swept in frequency, amplitude ratio and phase lag of the spool position's
fundamental).

SI inside: amplitudes and biases in m, frequencies in Hz (the test standard's unit), phase in
degrees, amplitude ratio in dB. Each frequency point is one independent simulation
(:class:`BiasedSineTest`), so a sweep is a list of tasks an executor may run in any order;
:func:`refinement_frequencies` adds a second round of points inside the brackets of the
-3 dB and -90 deg crossings, and :func:`crossing` interpolates them.

Why a bias: the piezo-valves are held shut by the bender's pre-compression (eq 34), so a small
demand about null must first wind the PID output past that preload before a valve opens; the
small-amplitude response about null is that of a dead band (the flow curve's threshold
measures it). About a held position one valve is already open against the flow force (eq 2)
and the small-signal response is that of the valve in its working range: small amplitudes are
therefore run about mid-stroke, X_max/2 (see :func:`default_bias`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from explorer.physics.transient.benches import SineTest
from explorer.physics.transient.model import DEM_SINE

__all__ = [
    "BiasedSineTest",
    "default_bias",
    "log_frequencies",
    "sine_point",
    "fundamental",
    "unwrap_lag",
    "crossing",
    "refinement_frequencies",
    "trim_at_lag",
    "FrequencyPoint",
]

#: the spool is taken to the bias and held this long before the sine starts [s]: longer than
#: the settling time of a half-stroke step of the paper's design (about 10 ms) and than the
#: 5 ms hold window of the step metrics
BIAS_HOLD = 30e-3


@dataclass(frozen=True)
class BiasedSineTest(SineTest):
    """Sine demand about a bias: X_ref = offset for t <= t_start, then
    offset + amplitude*sin(2 pi f (t - t_start)) [m].

    The model's compiled demand already carries an offset (``model.demand``, DEM_SINE); this
    test only fills it in. offset [m]; the other fields as :class:`SineTest`.
    """

    offset: float = 0.0

    def pack(self) -> np.ndarray:
        return np.array([DEM_SINE, self.amplitude, self.frequency, self.offset, self.t_start], dtype=float)

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        return self.offset + np.where(
            t > self.t_start, self.amplitude * np.sin(2 * math.pi * self.frequency * (t - self.t_start)), 0.0
        )


def default_bias(amplitude: float, stroke: float) -> float:
    """Mid-stroke bias X_max/2 [m] for an amplitude that fits beside it (amplitude <= X_max/2),
    null otherwise (the large amplitudes swing through null anyway). amplitude, stroke [m]."""
    return 0.5 * stroke if amplitude <= 0.5 * stroke + 1e-15 else 0.0


def log_frequencies(f_min: float, f_max: float, n: int) -> np.ndarray:
    """``n`` logarithmically spaced frequencies from f_min to f_max [Hz]."""
    if not (0 < f_min < f_max) or n < 2:
        raise ValueError("log_frequencies needs 0 < f_min < f_max and n >= 2")
    return np.geomspace(f_min, f_max, int(n))


def sine_point(
    frequency: float, amplitude: float, offset: float = 0.0, *, cycles: int = 2, settling_cycles: int = 2
) -> BiasedSineTest:
    """The test of one frequency point: ``settling_cycles`` discarded, ``cycles`` analysed; with a
    bias the spool is first held there for :data:`BIAS_HOLD`. frequency [Hz], amplitude and
    offset [m]."""
    return BiasedSineTest(
        frequency=float(frequency),
        amplitude=float(amplitude),
        cycles=int(cycles),
        settling_cycles=int(settling_cycles),
        t_start=BIAS_HOLD if offset else 0.0,
        offset=float(offset),
    )


@dataclass(frozen=True)
class FrequencyPoint:
    """Fundamental response at one frequency: amplitude ratio [dB] and phase lag [deg, > 0 when
    the spool lags, wrapped to (-180, 180]], mean position [m]."""

    frequency: float
    amplitude_ratio_db: float
    phase_lag_deg: float
    mean: float


def fundamental(t, X, X_ref, test: SineTest) -> FrequencyPoint:
    """Fundamental (first Fourier coefficient at the test frequency, trapezoidal integral over the
    analysed whole cycles) of X against X_ref, the bias removed. t [s], X, X_ref [m]."""
    t0 = test.t_start + test.settling_cycles * test.period
    sel = (t >= t0 - 1e-12) & (t <= test.duration + 1e-12)
    ts = t[sel]
    T = ts[-1] - ts[0]
    basis = np.exp(-1j * 2 * math.pi * test.frequency * (ts - test.t_start))
    x1 = 2.0 / T * np.trapezoid(X[sel] * basis, ts)
    r1 = 2.0 / T * np.trapezoid(X_ref[sel] * basis, ts)
    lag = math.degrees(np.angle(r1) - np.angle(x1))
    lag = (lag + 180.0) % 360.0 - 180.0
    if lag == -180.0:
        lag = 180.0
    ratio = abs(x1) / abs(r1)
    return FrequencyPoint(
        float(test.frequency),
        float(20 * math.log10(ratio)) if ratio > 0 else -math.inf,
        float(lag),
        float(np.trapezoid(X[sel], ts) / T),
    )


def unwrap_lag(frequencies, lags_deg) -> np.ndarray:
    """Phase lags [deg] made continuous along increasing frequency (each point within 180 deg of
    the previous one; the first taken as is: at the lowest frequency the lag is small)."""
    f = np.asarray(frequencies, dtype=float)
    order = np.argsort(f)
    lag = np.asarray(lags_deg, dtype=float)[order]
    out = np.degrees(np.unwrap(np.radians(lag)))
    res = np.empty_like(out)
    res[order] = out
    return res


def _first_bracket(f, y, level, falling: bool):
    """Index i of the first pair (i, i+1) of increasing f where y crosses ``level`` (downwards
    when ``falling``, else upwards); None if it never does."""
    for i in range(len(f) - 1):
        a, b = y[i], y[i + 1]
        if not (np.isfinite(a) and np.isfinite(b)):
            continue
        if falling and a > level >= b:
            return i
        if not falling and a < level <= b:
            return i
    return None


def crossing(frequencies, values, level: float, *, falling: bool) -> float:
    """Frequency [Hz] of the first crossing of ``level`` by ``values`` along increasing
    frequency, interpolated linearly in log f; NaN when it does not cross in the range.

    The -3 dB frequency: ``crossing(f, ratio_db, -3, falling=True)``; the -90 deg frequency:
    ``crossing(f, lag_deg, 90, falling=False)`` with the unwrapped lag."""
    f = np.asarray(frequencies, dtype=float)
    y = np.asarray(values, dtype=float)
    order = np.argsort(f)
    f, y = f[order], y[order]
    i = _first_bracket(f, y, level, falling)
    if i is None:
        return math.nan
    a, b = y[i], y[i + 1]
    w = (level - a) / (b - a)
    return float(math.exp(math.log(f[i]) + w * (math.log(f[i + 1]) - math.log(f[i]))))


def refinement_frequencies(frequencies, ratio_db, lag_deg, *, n: int = 3) -> list[float]:
    """Second-round frequencies [Hz]: ``n`` log-spaced points strictly inside the bracket of
    the first -3 dB crossing and of the first -90 deg crossing (lag unwrapped), so that the
    interpolation of :func:`crossing` spans a short interval."""
    f = np.asarray(frequencies, dtype=float)
    order = np.argsort(f)
    f = f[order]
    r = np.asarray(ratio_db, dtype=float)[order]
    lag = unwrap_lag(f, np.asarray(lag_deg, dtype=float)[order])
    out: list[float] = []
    for y, level, falling in ((r, -3.0, True), (lag, 90.0, False)):
        i = _first_bracket(f, y, level, falling)
        if i is None:
            continue
        inner = np.geomspace(f[i], f[i + 1], n + 2)[1:-1]
        out += [float(x) for x in inner]
    return sorted(set(out))


def trim_at_lag(frequencies, lag_deg, limit: float = 180.0) -> int:
    """Number of leading points (increasing frequency) to keep: up to and including the first
    point whose unwrapped lag passes ``limit`` [deg] (the sweep's upper end)."""
    lag = np.asarray(lag_deg, dtype=float)
    beyond = np.nonzero(lag >= limit)[0]
    return int(beyond[0] + 1) if beyond.size else int(lag.size)
