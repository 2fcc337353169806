"""Phase two ways on a rate-limited sine: the first harmonic (``phase_lag_deg``) and the time
shift of the mean-level crossings (``phase_lag_shift_deg``), each against an independent
computation from the same history: a least-squares fit of a sine and a cosine for the first,
crossing times found by root finding on the interpolated trace for the second."""

import math
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.optimize import brentq

from explorer.physics.transient.metrics import sine_metrics

F = 100.0  # Hz
A = 1e-3  # m


def _rate_limited(v_up, v_down, k=20000.0, tau=0.0, dt=2e-6, cycles=8):
    """X following X_ref = A sin(2 pi f t) through a rate limit, dY/dt = clip(k (X_ref - Y),
    -v_down, v_up), then (``tau`` > 0) a first-order lag tau dX/dt = Y - X: a spool at its
    speed limit behind a lagging drive, which moves as a rounded, skewed triangle."""
    t = np.arange(0.0, cycles / F + dt / 2, dt)
    ref = A * np.sin(2 * math.pi * F * t)
    y = np.zeros_like(t)
    x = np.zeros_like(t)
    for i in range(1, t.size):
        y[i] = y[i - 1] + dt * min(max(k * (ref[i - 1] - y[i - 1]), -v_down), v_up)
        x[i] = x[i - 1] + (dt / tau * (y[i - 1] - x[i - 1]) if tau > 0 else y[i] - x[i - 1])
    return t, ref, x


def _test_spec():
    # the measured cycles: 3 to 8 (the first three settle)
    return SimpleNamespace(
        t_start=0.0,
        settling_cycles=3,
        period=1 / F,
        sine_end=8 / F,
        frequency=F,
        null_time=0.0,
        duration=8 / F,
    )


def _independent(t, ref, x):
    sel = t >= 3 / F - 1e-12
    ts, r, y = t[sel], ref[sel], x[sel]
    w = 2 * math.pi * F
    M = np.column_stack([np.sin(w * ts), np.cos(w * ts), np.ones_like(ts)])
    (a, b, _), *_ = np.linalg.lstsq(M, y, rcond=None)
    first = -math.degrees(math.atan2(b, a))  # y ~ |.| sin(w t - lag): the demand has phase 0

    def crossings(sig):
        m = sig.mean()
        f = lambda tt: np.interp(tt, ts, sig) - m  # noqa: E731
        out = []
        idx = np.nonzero(np.diff(np.sign(sig - m)) != 0)[0]
        for i in idx:
            tc = brentq(f, ts[i], ts[i + 1])
            out.append((tc, 1 if sig[i + 1] > sig[i] else -1))
        return out

    cd, cr = crossings(r), crossings(y)
    T = 1 / F
    shifts = []
    for td, sd in cd:
        cands = [tr - td for tr, sr in cr if sr == sd]
        cands = [(c + T / 2) % T - T / 2 for c in cands]
        shifts.append(min(cands, key=abs))
    return first, 360 * F * float(np.mean(shifts))


CASES = {"triangle": (0.25, 0.25, 0.0), "skewed": (0.35, 0.2, 0.0), "lagged": (0.35, 0.35, 2e-3)}


@pytest.mark.parametrize("case", list(CASES))
def test_both_phases_against_an_independent_computation(case):
    v_up, v_down, tau = CASES[case]
    t, ref, x = _rate_limited(v_up, v_down, tau=tau)
    m = sine_metrics(t, {"X": x, "X_ref": ref}, _test_spec())
    first, shift = _independent(t, ref, x)
    assert m["phase_lag_deg"] == pytest.approx(first, abs=0.2)
    assert m["phase_lag_shift_deg"] == pytest.approx(shift, abs=0.2)
    sel = t >= 3 / F
    assert m["X_reached_mm"] == pytest.approx(0.5 * np.ptp(x[sel]) * 1e3, rel=1e-9)
    assert m["X_reached_mm"] < 0.7  # rate-limited: the spool does not reach the 1 mm demand


def test_the_two_measures_part_on_a_lagged_triangle():
    """A rate-limited spool behind a 2 ms lag: the crossings lag by more than 2 deg beyond the
    first harmonic (a symmetric triangle's crossings and first harmonic coincide)."""
    v_up, v_down, tau = CASES["lagged"]
    t, ref, x = _rate_limited(v_up, v_down, tau=tau)
    m = sine_metrics(t, {"X": x, "X_ref": ref}, _test_spec())
    assert abs(m["phase_lag_shift_deg"] - m["phase_lag_deg"]) > 2.0, m
