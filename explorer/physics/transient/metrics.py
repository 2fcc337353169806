"""Metrics of a transient run, computed from the sampled time history (SI arrays in,
display units out; keys carry the unit as a suffix).

All metrics use the output grid of the run (``solver.output_step``, 10 us by default), so
time metrics are resolved to that step.
"""

from __future__ import annotations

import math

import numpy as np

from explorer.core.units import DISPLAY_FACTOR

__all__ = [
    "common_metrics",
    "step_metrics",
    "sine_metrics",
    "null_metrics",
    "limit_cycle",
    "mean_level_crossings",
    "WORST",
    "WORST_REPEAT_SUFFIX",
]

_MM = DISPLAY_FACTOR["mm"]
_UM = DISPLAY_FACTOR["um"]
_MS = DISPLAY_FACTOR["ms"]
_LPM = DISPLAY_FACTOR["lpm"]
_BAR = DISPLAY_FACTOR["bar"]


def _window(t, t0, t1, *, closed=True) -> slice:
    """The samples of the sorted grid ``t`` with t0 <= t <= t1 (``closed``; else t0 <= t < t1)
    as a slice: the same samples as the boolean mask, found by bisection instead of a pass
    over the whole history (a step test's windows are a few hundred of its 12 000 samples).
    Empty when t1 < t0 or either is NaN, as the mask is."""
    if not t0 <= t1:
        return slice(0, 0)
    return slice(
        int(np.searchsorted(t, t0, "left")), int(np.searchsorted(t, t1, "right" if closed else "left"))
    )


def _mean(a) -> float:
    """Mean of the samples ``a`` of a window (NaN if it is empty)."""
    return float(np.mean(a)) if a.size else math.nan


def _ptp(a) -> float:
    """Peak-to-peak of the samples ``a`` of a window (NaN if it is empty)."""
    return float(np.ptp(a)) if a.size else math.nan


def common_metrics(t, h) -> dict:
    """Largest values over the whole run.

    ``h``: dict of SI arrays (X, v, x_l, x_r, qv_l, qv_r, ...). Keys:

    * ``x_open_max_mm``, ``x_open_max_l_mm``, ``x_open_max_r_mm``: largest piezo-valve
      opening max(x, 0) of either / each valve [mm];
    * ``v_max_mps``: largest spool speed |dX/dt| [m/s];
    * ``qv_max_lpm`` (and ``_l``, ``_r``): largest piezo-valve flow [L/min];
    * ``p_min_bar``: lowest pilot pressure of either node [bar abs];
    * ``V_amp_max_V``: largest amplifier output |V_amp| of either amplifier, eq (21) [V] (the
      drive swing the hysteresis remnant of eq (24) after the test follows; absent when ``h``
      has no amplifier states).
    """
    xl = np.maximum(h["x_l"], 0.0)
    xr = np.maximum(h["x_r"], 0.0)
    extra = {}
    if "Va_l" in h and "Va_r" in h:
        extra["V_amp_max_V"] = float(max(np.abs(h["Va_l"]).max(), np.abs(h["Va_r"]).max()))
    return {
        "x_open_max_mm": float(max(xl.max(), xr.max()) * _MM),
        "x_open_max_l_mm": float(xl.max() * _MM),
        "x_open_max_r_mm": float(xr.max() * _MM),
        "v_max_mps": float(np.abs(h["v"]).max()),
        "qv_max_lpm": float(max(h["qv_l"].max(), h["qv_r"].max()) * _LPM),
        "qv_max_l_lpm": float(h["qv_l"].max() * _LPM),
        "qv_max_r_lpm": float(h["qv_r"].max() * _LPM),
        "p_min_bar": float(min(h["p_l"].min(), h["p_r"].min()) * _BAR),
        **extra,
    }


#: The bad direction of each step metric, for its ``<metric>_worst`` column over the
#: repeats: "max" larger is worse (a NaN, never reached / never settled, is worst of all),
#: "abs" larger magnitude is worse (the signed value of that repeat is kept), "any" True is
#: worse. ``hunting_frequency_Hz_worst`` is the frequency of the repeat with the largest
#: hunting amplitude. Metrics not listed (Q_setpoint_lpm, dp_hold_bar) have no bad direction
#: and no ``_worst`` column.
WORST = {
    "rise_time_ms": "max",
    "overshoot_pct": "max",
    "settling_time_ms": "max",
    "steady_state_error_um": "abs",
    "hold_ripple_um": "max",
    "hunting": "any",
    "hunting_amplitude_um": "max",
    "x_hold_l_um": "max",
    "x_hold_r_um": "max",
    "q_null_lpm": "max",
    "q_null_total_lpm": "max",
    "q_null_l_lpm": "max",
    "q_null_r_lpm": "max",
    "x_null_l_um": "max",
    "x_null_r_um": "max",
    "X_null_um": "abs",
    "X_null_ripple_um": "max",
    "fall_time_ms": "max",
}


def limit_cycle(t, y, *, threshold=0.0, min_cycles=2, sustain=0.5):
    """Limit-cycle detector on one window of a signal: (hunting, peak_to_peak, frequency).

    The signal y(t) [any unit] oscillates when it crosses its window midrange back and forth at
    least ``min_cycles`` whole times through a Schmitt band of +-1/4 of its peak-to-peak
    (so noise and a monotone drift count no crossing) and the peak-to-peak of the second
    half of the window is at least ``sustain`` times that of the first half (a decaying
    transient is not a limit cycle). ``hunting`` is True when it oscillates with a
    peak-to-peak above ``threshold`` [unit of y]. Returns the peak-to-peak over the window
    (0 if it does not oscillate) and the frequency [Hz] from the first to the last crossing
    (NaN if it does not oscillate).
    """
    if y.size < 4:
        return False, 0.0, math.nan
    ptp = float(y.max() - y.min())
    if not ptp > 0.0:
        return False, 0.0, math.nan
    m = 0.5 * float(y.max() + y.min())  # midrange: unbiased by a partial cycle in the window
    side = np.where(y > m + ptp / 4, 1, np.where(y < m - ptp / 4, -1, 0))
    k = np.nonzero(side)[0]
    changes = k[1:][np.diff(side[k]) != 0]
    half = y.size // 2
    first, second = np.ptp(y[:half]), np.ptp(y[half:])
    oscillating = changes.size >= 2 * min_cycles and second >= sustain * first
    if not oscillating:
        return False, 0.0, math.nan
    freq = (changes.size - 1) / (2.0 * (t[changes[-1]] - t[changes[0]]))
    return bool(ptp > threshold), ptp, float(freq)


def _repeat_metrics(
    t,
    h,
    s,
    rise,
    fall,
    end,
    *,
    rise_fraction,
    settle_band,
    average_time,
    hunting_window,
    hunting_threshold,
    hunting_min_cycles,
    fall_fraction,
):
    """The metrics of one repeat 0 -> s -> 0 (rising edge at ``rise``, falling at ``fall``,
    end of the zero phase at ``end``); see :func:`step_metrics`."""
    X = h["X"]
    out = {}
    on = _window(t, rise, fall)
    sgn = 1.0 if s >= 0 else -1.0
    tt = t[on]
    xx = sgn * X[on]
    sa = abs(s)
    hit = np.nonzero(xx >= rise_fraction * sa)[0]
    out["rise_time_ms"] = float((tt[hit[0]] - rise) * _MS) if hit.size else math.nan
    out["overshoot_pct"] = float(max(xx.max() - sa, 0.0) / sa * 100.0)
    outside = np.nonzero(np.abs(xx - sa) > settle_band * sa)[0]
    if outside.size == 0:
        out["settling_time_ms"] = 0.0
    elif outside[-1] == tt.size - 1:
        out["settling_time_ms"] = math.nan
    else:
        out["settling_time_ms"] = float((tt[outside[-1] + 1] - rise) * _MS)
    hold = fall - rise
    hw = min(hunting_window, hold / 2)
    hsel = _window(t, fall - hw, fall, closed=False)
    hunt, amp, freq = limit_cycle(
        t[hsel], X[hsel], threshold=hunting_threshold * sa, min_cycles=hunting_min_cycles
    )
    out["hunting"] = hunt
    out["hunting_amplitude_um"] = amp * _UM
    out["hunting_frequency_Hz"] = freq
    # the steady-state window: at least average_time and two periods of a limit cycle
    avg = average_time if math.isnan(freq) else max(average_time, 2.0 / freq)
    avg = min(avg, hold / 2)
    w0, w1 = fall - avg, fall - 1e-12
    win = _window(t, w0, w1)
    Xw = X[win]
    out["steady_state_error_um"] = _mean(Xw - s) * _UM
    out["hold_ripple_um"] = float((Xw.max() - Xw.min()) * _UM) if Xw.size else math.nan
    out["Q_setpoint_lpm"] = _mean(h["Q_main"][win]) * _LPM
    out["x_hold_l_um"] = _mean(np.maximum(h["x_l"][win], 0.0)) * _UM
    out["x_hold_r_um"] = _mean(np.maximum(h["x_r"][win], 0.0)) * _UM
    out["dp_hold_bar"] = _mean(h["p_l"][win] - h["p_r"][win]) * _BAR
    out.update(null_metrics(t, h, end - min(average_time, end - fall), end))
    off = _window(t, fall, end)
    down = np.nonzero(sgn * X[off] <= fall_fraction * sa)[0]
    out["fall_time_ms"] = float((t[off][down[0]] - fall) * _MS) if down.size else math.nan
    return out


def null_metrics(t, h, z0, z1) -> dict:
    """Leakage at null over the window [z0, z1] [s] (means):

    ``q_null_l_lpm``, ``q_null_r_lpm``: flow through each piezo-valve [L/min];
    ``q_null_lpm``, the larger of the two: leakage per valve, as the simplified model's
    ``q_null_lpm`` (both valves leak alike when seated); ``q_null_total_lpm``, their sum (the
    whole pilot stage); ``x_null_l_um``, ``x_null_r_um``: openings max(x, 0) there [um];
    ``X_null_um``: spool position there [um]; ``X_null_ripple_um``: its peak-to-peak there [um]
    (large when the loop has not come to rest at null: the leakage is then that of a moving
    valve, not of the null).
    """
    w = _window(t, z0, z1)
    ql = _mean(h["qv_l"][w])
    qr = _mean(h["qv_r"][w])
    return {
        "q_null_lpm": max(ql, qr) * _LPM,
        "q_null_total_lpm": (ql + qr) * _LPM,
        "q_null_l_lpm": ql * _LPM,
        "q_null_r_lpm": qr * _LPM,
        "x_null_l_um": _mean(np.maximum(h["x_l"][w], 0.0)) * _UM,
        "x_null_r_um": _mean(np.maximum(h["x_r"][w], 0.0)) * _UM,
        "X_null_um": _mean(h["X"][w]) * _UM,
        "X_null_ripple_um": _ptp(h["X"][w]) * _UM,
    }


#: suffix of the column that names the repeat (1 = the first, virgin, step) holding a metric's
#: ``_worst`` value; ``repeats`` is the number of repeats of the step test
WORST_REPEAT_SUFFIX = "_worst_repeat"


def _worst_repeat(values, how) -> int:
    """The repeat (1-based) whose value :func:`_worst` reports: the first NaN, else the first of
    the largest (magnitude, for "abs"; the first True for "any")."""
    if how == "any":
        return next((i + 1 for i, v in enumerate(values) if v), 1)
    vals = np.asarray(values, dtype=float)
    nan = np.flatnonzero(np.isnan(vals))
    if nan.size:
        return int(nan[0]) + 1
    return int(np.argmax(np.abs(vals) if how == "abs" else vals)) + 1


def _worst(values, how):
    if how == "any":
        return bool(any(values))
    vals = np.asarray(values, dtype=float)
    if np.isnan(vals).any():
        return math.nan
    if how == "abs":
        return float(vals[np.argmax(np.abs(vals))])
    return float(vals.max())


def step_metrics(
    t,
    h,
    test,
    *,
    rise_fraction=0.9,
    settle_band=0.02,
    average_time=5e-3,
    hunting_window=10e-3,
    hunting_threshold=0.02,
    hunting_min_cycles=1,
    fall_fraction=0.1,
) -> dict:
    """Metrics of a :class:`~explorer.physics.transient.benches.StepTest` (0 -> s -> 0, repeated).

    The plain names are those of the LAST repeat (a real valve is never in the virgin
    hysteresis state every run starts from); ``<name>_first`` is the first (virgin) repeat's,
    ``<name>_worst`` the worst over all repeats in the direction of :data:`WORST`, and
    ``<name>_worst_repeat`` which repeat that is (1: the virgin step; ``repeats`` the number of
    repeats). With one repeat all three are equal. Per repeat, with s the step, t_r its rising edge, t_f the
    falling edge and t_e the end of its zero phase (definitions as arguments, like
    python-control's ``step_info``):

    * ``rise_time_ms``: first time after t_r at which X reaches ``rise_fraction`` (0.9) of s,
      minus t_r [ms] (NaN if it never does within the hold: the rise time to 90 % of [1]);
    * ``overshoot_pct``: (max X on [t_r, t_f] - s)/s * 100, not below 0 [%];
    * ``settling_time_ms``: time after t_r from which |X - s| <= ``settle_band`` (2 %) of s
      without leaving the band up to t_f [ms] (NaN if X is outside the band at t_f: never settled);
    * ``hunting``, ``hunting_amplitude_um``, ``hunting_frequency_Hz``: the limit-cycle
      detector :func:`limit_cycle` on X over the last ``hunting_window`` (10 ms, at most half
      the hold) before t_f: a sustained oscillation of at least ``hunting_min_cycles`` (1)
      cycles; ``hunting`` when its peak-to-peak exceeds ``hunting_threshold`` (2 %: +-1 %, half
      the +-2 % settling band) of s;
      amplitude peak-to-peak [um] (0 without an oscillation), frequency [Hz] (NaN without);
    * ``steady_state_error_um``: mean of X - s over the steady window before t_f [um]: the
      last ``average_time`` (5 ms: longer than the period of the hunting of the error split
      at a held set point, about 3.6 ms, so the mean does not depend on its phase) or two
      periods of a detected oscillation if longer, at most half the hold;
    * ``hold_ripple_um``: peak-to-peak of X over that window [um];
    * ``Q_setpoint_lpm``: main-stage flow P->A at the set point, eq (5), mean over the same
      window [L/min];
    * ``x_hold_l_um``, ``x_hold_r_um``: openings max(x, 0) of each valve over that window [um];
      the valve that holds the spool against the flow force stays slightly open;
    * ``dp_hold_bar``: p_l - p_r over that window [bar];
    * the null leakage after the return, :func:`null_metrics` over the last
      ``average_time`` of the zero phase: ``q_null_lpm`` (per valve, the larger),
      ``q_null_total_lpm``, ``q_null_l_lpm``, ``q_null_r_lpm``, ``x_null_l_um``,
      ``x_null_r_um``, ``X_null_um`` (so the plain ``q_null_lpm`` is measured after the last
      return to zero of the test);
    * ``fall_time_ms``: first time after t_f at which X is below ``fall_fraction`` (0.1) of
      s, minus t_f [ms].

    References: [1] Tamburrano et al., Energies 13 2267 (2020), Sect. 5.
    """
    opts = dict(
        rise_fraction=rise_fraction,
        settle_band=settle_band,
        average_time=average_time,
        hunting_window=hunting_window,
        hunting_threshold=hunting_threshold,
        hunting_min_cycles=hunting_min_cycles,
        fall_fraction=fall_fraction,
    )
    reps = [_repeat_metrics(t, h, test.step, rise, fall, end, **opts) for rise, fall, end in test.edges()]
    out = dict(reps[-1])
    for k, v in reps[0].items():
        out[f"{k}_first"] = v
    for k, how in WORST.items():
        out[f"{k}_worst"] = _worst([r[k] for r in reps], how)
        out[f"{k}{WORST_REPEAT_SUFFIX}"] = _worst_repeat([r[k] for r in reps], how)
    out["repeats"] = len(reps)
    amps = [r["hunting_amplitude_um"] for r in reps]
    out["hunting_frequency_Hz_worst"] = reps[int(np.argmax(amps))]["hunting_frequency_Hz"]
    return out


def mean_level_crossings(t, y, level, band):
    """Times [s] at which ``y`` crosses ``level``: (rising, falling), each linearly interpolated
    between the two samples around the crossing. A crossing counts once the signal has gone
    from beyond ``level - band`` to beyond ``level + band`` (or back: a Schmitt band, so a
    ripple or a hunting oscillation on the way through the level counts once); its time is
    the last crossing of the level itself before the far side of the band was reached."""
    side = np.where(y > level + band, 1, np.where(y < level - band, -1, 0))
    k = np.nonzero(side)[0]
    if k.size < 2:
        return np.zeros(0), np.zeros(0)
    turns = np.nonzero(np.diff(side[k]) != 0)[0]
    rising, falling = [], []
    for i in turns:
        a, b = k[i], k[i + 1]  # last sample on the old side of the band, first on the new
        seg = y[a : b + 1] - level
        # the last sign change of y - level on [a, b]
        ch = np.nonzero(np.signbit(seg[:-1]) != np.signbit(seg[1:]))[0]
        j = a + (int(ch[-1]) if ch.size else 0)
        y0, y1 = y[j] - level, y[j + 1] - level
        tc = t[j] + (t[j + 1] - t[j]) * (y0 / (y0 - y1) if y0 != y1 else 0.0)
        (rising if side[b] > 0 else falling).append(float(tc))
    return np.asarray(rising), np.asarray(falling)


def _shift_lag_deg(t, x_ref, x, f):
    """360 f times the mean time shift between the demand's and the response's crossings of
    their own mean levels [deg] (> 0 when the response lags), over the window of ``t``: each
    crossing of the demand paired with the response's crossing in the same direction nearest
    to it, the shift taken in (-T/2, T/2]. NaN when the response does not cross its mean
    (the Schmitt band is 10 % of each signal's peak-to-peak)."""
    T = 1.0 / f
    shifts = []
    for sig_d, sig_r in zip(
        mean_level_crossings(t, x_ref, float(np.mean(x_ref)), 0.1 * float(np.ptp(x_ref))),
        mean_level_crossings(t, x, float(np.mean(x)), 0.1 * float(np.ptp(x))),
    ):
        if sig_r.size == 0:
            continue
        for td in sig_d:
            d = (sig_r - td + 0.5 * T) % T - 0.5 * T  # wrapped into [-T/2, T/2)
            shifts.append(float(d[np.argmin(np.abs(d))]))
    if not shifts:
        return math.nan
    return float(360.0 * f * np.mean(shifts))


def sine_metrics(t, h, test, *, average_time=5e-3) -> dict:
    """Fundamental response to a :class:`~explorer.physics.transient.benches.SineTest`.

    Over the ``cycles`` whole periods after the ``settling_cycles`` (trapezoidal Fourier
    integral of X and X_ref at the test frequency f):

    * ``amplitude_ratio_db``: 20 log10(|X_1|/|X_ref,1|) [dB];
    * ``phase_lag_deg``: arg(X_ref,1) - arg(X_1) in (-180, 180] [deg], > 0 when X lags (the
      first harmonic, as the frequency response of ISO 10770-1);
    * ``phase_lag_shift_deg``: 360 f times the time shift between the demand's and the
      response's crossings of their own mean levels, averaged over the crossings (rising and
      falling) of those cycles [deg], > 0 when X lags: what an engineer reads off a trace. The
      two agree for a sinusoidal response and part when the response is distorted (a
      rate-limited spool moving as a triangle);
    * ``X_amplitude_mm``: |X_1| [mm]; ``X_reached_mm``: the amplitude reached, half the
      peak-to-peak of X over those cycles [mm]; ``X_mean_um``: mean of X over them [um];

    and, with a null hold (``null_time`` > 0) and the flows in ``h``, the null leakage after
    the return to zero, :func:`null_metrics` over the last ``average_time`` (5 ms, at most
    the hold) of the test: ``q_null_lpm``, ``q_null_total_lpm``, ``q_null_l_lpm``, ...
    """
    t0 = test.t_start + test.settling_cycles * test.period
    t1 = test.sine_end
    sel = (t >= t0 - 1e-12) & (t <= t1 + 1e-12)
    ts = t[sel]
    w = 2 * math.pi * test.frequency
    basis = np.exp(-1j * w * (ts - test.t_start))
    T = ts[-1] - ts[0]

    def fundamental(y):
        return 2.0 / T * np.trapezoid(y[sel] * basis, ts)

    x1 = fundamental(h["X"])
    r1 = fundamental(h["X_ref"])
    lag = math.degrees(np.angle(r1) - np.angle(x1))
    lag = (lag + 180.0) % 360.0 - 180.0
    if lag == -180.0:
        lag = 180.0
    out = {
        "amplitude_ratio_db": float(20 * math.log10(abs(x1) / abs(r1))),
        "phase_lag_deg": float(lag),
        "phase_lag_shift_deg": _shift_lag_deg(ts, h["X_ref"][sel], h["X"][sel], test.frequency),
        "X_amplitude_mm": float(abs(x1) * _MM),
        "X_reached_mm": float(0.5 * np.ptp(h["X"][sel]) * _MM),
        "X_mean_um": float(np.trapezoid(h["X"][sel], ts) / T * _UM),
    }
    if test.null_time > 0 and "qv_l" in h:
        out.update(null_metrics(t, h, test.duration - min(average_time, test.null_time), test.duration))
    return out
