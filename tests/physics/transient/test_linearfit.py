"""The equivalent second-order model (explorer.physics.transient.linearfit)."""

from __future__ import annotations

import numpy as np
import pytest

from explorer.physics.transient.linearfit import fit_second_order, second_order_response


def test_second_order_fit_recovers_a_known_transfer_function():
    f = np.geomspace(5, 400, 25)
    g = second_order_response(f, 1200.0, 0.45, 2e-4)  # scipy.signal.freqs, independent of the fit
    sol = fit_second_order(f, 20 * np.log10(np.abs(g)), -np.degrees(np.unwrap(np.angle(g))))
    assert sol.omega_n == pytest.approx(1200.0, rel=1e-4)
    assert sol.zeta == pytest.approx(0.45, rel=1e-4)
    assert sol.dead_time == pytest.approx(2e-4, rel=1e-3)
