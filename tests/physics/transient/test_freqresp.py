"""The frequency-response bench (explorer.physics.transient.freqresp): crossings and their
refinement on a first-order lag."""

from __future__ import annotations

import math

import numpy as np
import pytest

from explorer.physics.transient.freqresp import crossing, refinement_frequencies, unwrap_lag


def test_crossing_and_refinement_on_a_first_order_lag():
    """First order 1/(1 + s/w_c): -3.01 dB and 45 deg at f_c; -90 deg never. The refinement
    round brings the interpolated crossing closer."""
    fc = 80.0

    def response(f):
        return -10 * np.log10(1 + (f / fc) ** 2), np.degrees(np.arctan(f / fc))

    level = -10 * math.log10(2)
    f = np.geomspace(5, 500, 12)
    ratio, lag = response(f)
    coarse = crossing(f, ratio, level, falling=True)
    assert coarse == pytest.approx(fc, rel=0.03)
    assert crossing(f, lag, 45.0, falling=False) == pytest.approx(fc, rel=0.03)
    assert math.isnan(crossing(f, lag, 90.0, falling=False))
    extra = np.array(refinement_frequencies(f, ratio, lag, n=3))
    assert len(extra) == 3 and all(f[0] < x < f[-1] for x in extra)
    f2 = np.r_[f, extra]
    r2, _ = response(f2)
    fine = crossing(f2, r2, level, falling=True)
    assert abs(fine - fc) < 0.5 * abs(coarse - fc)
    assert np.allclose(unwrap_lag([1, 2, 3], [170.0, -175.0, -160.0]), [170.0, 185.0, 200.0])
