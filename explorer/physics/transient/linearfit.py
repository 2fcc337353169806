"""Equivalent linear model of the valve: a second-order transfer function with an optional dead
time, G(s) = omega_n^2 exp(-s tau) / (s^2 + 2 zeta omega_n s + omega_n^2), fitted to a measured
(simulated) frequency response, the form servo engineers use for a valve in system design
(Merritt, Hydraulic Control Systems, 1967, Sect. 5.6; Jelali and Kroll, Hydraulic Servo-systems,
2003, Sect. 4.4).

The transfer function is evaluated by :func:`scipy.signal.freqs`; its parameters are found by
:func:`scipy.optimize.least_squares` on the complex error over the measured points (real and
imaginary parts), bounded to omega_n > 0, zeta > 0, tau >= 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares
from scipy.signal import freqs

__all__ = ["SecondOrder", "fit_second_order", "second_order_response"]


@dataclass(frozen=True)
class SecondOrder:
    """Fitted model: omega_n [rad/s], zeta [-], dead_time [s]; rms_error: rms of
    |G_fit - G_data| over the points [-]; n_points: how many were fitted."""

    omega_n: float
    zeta: float
    dead_time: float
    rms_error: float
    n_points: int

    @property
    def f_n(self) -> float:
        """Natural frequency [Hz]."""
        return self.omega_n / (2 * math.pi)


def second_order_response(frequencies, omega_n: float, zeta: float, dead_time: float = 0.0) -> np.ndarray:
    """Complex G(j 2 pi f) of the second-order model (scipy.signal.freqs) with the dead time
    exp(-j omega tau). frequencies [Hz]."""
    w = 2 * math.pi * np.asarray(frequencies, dtype=float)
    _, h = freqs([omega_n**2], [1.0, 2 * zeta * omega_n, omega_n**2], worN=w)
    return h * np.exp(-1j * w * dead_time)


def fit_second_order(frequencies, ratio_db, lag_deg, *, dead_time: bool = True) -> SecondOrder:
    """Fit :class:`SecondOrder` to a frequency response: frequencies [Hz], amplitude ratio [dB],
    phase lag [deg, positive lag, unwrapped]. Start from the -90 deg point (omega_n there,
    zeta from the amplitude ratio there: |G| = 1/(2 zeta) at omega_n)."""
    f = np.asarray(frequencies, dtype=float)
    mag = 10 ** (np.asarray(ratio_db, dtype=float) / 20.0)
    lag = np.radians(np.asarray(lag_deg, dtype=float))
    ok = np.isfinite(f) & np.isfinite(mag) & np.isfinite(lag)
    f, mag, lag = f[ok], mag[ok], lag[ok]
    data = mag * np.exp(-1j * lag)
    i90 = int(np.argmin(np.abs(lag - math.pi / 2)))
    wn0 = 2 * math.pi * f[i90]
    z0 = float(np.clip(1.0 / (2.0 * max(mag[i90], 1e-3)), 0.05, 5.0))

    def residual(p):
        wn, z = math.exp(p[0]), p[1]
        tau = p[2] if dead_time else 0.0
        e = second_order_response(f, wn, z, tau) - data
        return np.r_[e.real, e.imag]

    x0 = [math.log(wn0), z0] + ([0.0] if dead_time else [])
    lo = [math.log(1.0), 1e-3] + ([0.0] if dead_time else [])
    hi = [math.log(1e6), 20.0] + ([0.1] if dead_time else [])
    sol = least_squares(residual, x0, bounds=(lo, hi), x_scale="jac")
    r = residual(sol.x)
    rms = float(np.sqrt(np.mean(r[: f.size] ** 2 + r[f.size :] ** 2)))
    return SecondOrder(
        float(math.exp(sol.x[0])), float(sol.x[1]), float(sol.x[2]) if dead_time else 0.0, rms, int(f.size)
    )
