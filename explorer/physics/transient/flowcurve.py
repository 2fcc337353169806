"""Flow-curve bench of the full model, in the manner of ISO 10770-1: a slow triangular
command over the full stroke and back, the main-stage flow against the command, and from it
flow gain, linearity, symmetry, hysteresis and threshold.

SI inside (m, s, m^3/s); the figures of merit come out as % of the rated command (X_max)
or of the rated flow (the flow at X_max), the way datasheets give them.

The flow is the load flow of eq (5) with A and B joined (no load), signed:
Q_L = C_D (A_PA - A_PB) sqrt((p_P - p_T)/rho0), with the model's own join of the metering
and leakage areas, eqs (3)-(4) (``pilot.area_join``): positive for X > 0, zero at null. The
spool is position-controlled, so the flow curve is the spool position's response to a slow
ramp mapped through eq (5).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from explorer.physics.transient.benches import DemandTest
from explorer.physics.transient.model import DEM_LINEAR

__all__ = ["RampTest", "triangle_test", "hold_test", "load_flow", "FlowCurve", "flow_curve"]

#: the sweep from -X_max to +X_max lasts this long by default [s]: 5 mm/s for the paper's 1 mm
#: stroke, 2 % of its 0.25 m/s design velocity, slow enough that the curve is quasi-static
#: (ISO 10770-1 asks for a cycle slow enough that dynamic effects do not show)
SWEEP_TIME = 0.4

#: a spool movement this large [m] counts as "moved" for the threshold: 1 um, 0.1 % of the
#: paper's stroke, the resolution of a good LVDT
MOVE_BAND = 1e-6


@dataclass(frozen=True)
class RampTest(DemandTest):
    """Piecewise-linear demand through the knots (times [s], positions [m]); constant after the
    last knot. The knots are the integrator's restart points (slope discontinuities).

    A :class:`DemandTest` whose packed form is the knots themselves (no sampling of a Python
    function), with plain float fields so it hashes into a stable cache key."""

    demand: Callable | None = None
    duration: float = 0.0
    times: tuple = ()
    positions: tuple = ()

    kind = "demand"

    def __post_init__(self):
        if len(self.times) < 2 or len(self.times) != len(self.positions):
            raise ValueError("RampTest needs at least two knots and as many positions as times")
        if any(b <= a for a, b in zip(self.times, self.times[1:])) or self.times[0] != 0.0:
            raise ValueError("RampTest times must start at 0 and increase")
        object.__setattr__(self, "duration", float(self.times[-1]))
        object.__setattr__(self, "breaks", tuple(float(t) for t in self.times[1:-1]))

    def pack(self) -> np.ndarray:
        n = len(self.times)
        return np.array([DEM_LINEAR, n, 0.0, 0.0, *self.times, *self.positions], dtype=float)

    def __call__(self, t):
        return np.interp(np.asarray(t, dtype=float), self.times, self.positions)


def triangle_test(stroke: float, sweep_time: float = SWEEP_TIME) -> RampTest:
    """0 -> +stroke -> -stroke -> +stroke -> 0 at a constant rate 2*stroke/sweep_time:
    a falling branch (+ to -) and a rising branch (- to +) over the whole stroke. stroke [m],
    sweep_time [s]."""
    h = 0.5 * sweep_time
    times = (0.0, h, h + sweep_time, h + 2 * sweep_time, 2 * h + 2 * sweep_time)
    return RampTest(times=times, positions=(0.0, stroke, -stroke, stroke, 0.0))


def hold_test(position: float, hold_time: float = 40e-3, ramp_time: float = 5e-3) -> RampTest:
    """Go to ``position`` [m] in ``ramp_time`` and hold it until ``hold_time`` [s]."""
    return RampTest(times=(0.0, ramp_time, hold_time), positions=(0.0, float(position), float(position)))


def load_flow(X, system) -> np.ndarray:
    """Signed load flow [m^3/s] at spool position X [m], eq (5) with A and B joined:
    C_D (A_PA - A_PB) sqrt((p_P - p_T)/rho0), the areas of eqs (3)-(4) joined as the model
    joins them (``pilot.area_join``)."""
    X = np.asarray(X, dtype=float)
    ms, op, oil = system.main_stage, system.operating_point, system.oil
    b = ms.slot_width
    Al = b * ms.radial_clearance
    if system.pilot.area_join == "max":
        Apos = np.maximum(b * np.maximum(X, 0.0), Al)
        Aneg = np.maximum(b * np.maximum(-X, 0.0), Al)
    else:
        Apos = b * np.maximum(X, 0.0) + Al
        Aneg = b * np.maximum(-X, 0.0) + Al
    return (
        oil.discharge_coefficient
        * (Apos - Aneg)
        * math.sqrt((op.supply_pressure - op.tank_pressure) / oil.density)
    )


@dataclass(frozen=True)
class FlowCurve:
    """Figures of the flow curve (SI, % of rated command X_max or rated flow Q(X_max)).

    flow_gain_null [m^3/s per m]: slope of the normal flow curve over |command| <= 5 % of
    rated; flow_gain_mid: over 40-60 % of rated, both polarities averaged; normal_gain_pos,
    normal_gain_neg: the normal flow gain of each polarity (least-squares line through the
    origin over 5-95 % of rated); linearity_pct: largest deviation of the normal flow curve
    from the normal-gain line, % of rated flow; symmetry_pct: |K+ - K-|/max(K+, K-) * 100;
    hysteresis_pct: largest command difference between the branches at equal flow, % of rated
    command; threshold_pct: largest command change, after a reversal or from rest at null,
    before the spool has moved :data:`MOVE_BAND`, % of rated command; rated_flow [m^3/s].
    """

    flow_gain_null: float
    flow_gain_mid: float
    normal_gain_pos: float
    normal_gain_neg: float
    linearity_pct: float
    symmetry_pct: float
    hysteresis_pct: float
    threshold_pct: float
    rated_flow: float


def _branch(t, cmd, Q, t0, t1):
    sel = (t >= t0) & (t <= t1)
    return cmd[sel], Q[sel]


def _command_at_flow(cmd, Q, levels):
    """Command at each flow level on one branch (Q made monotonic in command order)."""
    order = np.argsort(cmd)
    c, q = cmd[order], Q[order]
    q = np.maximum.accumulate(q)
    keep = np.r_[True, np.diff(q) > 0]
    return np.interp(levels, q[keep], c[keep], left=np.nan, right=np.nan)


def _threshold(t, cmd, X, rest_end, reversals, stroke):
    worst = 0.0
    # from rest at null: the command when the spool has first moved MOVE_BAND
    sel = t <= rest_end
    moved = np.nonzero(np.abs(X[sel] - X[0]) >= MOVE_BAND)[0]
    if moved.size:
        worst = max(worst, abs(cmd[sel][moved[0]] - cmd[0]))
    for tr, sign in reversals:
        after = t >= tr
        ca, xa = cmd[after], X[after]
        # the spool's extreme after the reversal (it may still coast on), then back by the band
        ext = np.maximum.accumulate(sign * xa)
        back = np.nonzero(ext - sign * xa >= MOVE_BAND)[0]
        if back.size:
            worst = max(worst, abs(ca[back[0]] - ca[0]))
    return worst / stroke * 100.0


def flow_curve(t, X_ref, X, system, test: RampTest) -> FlowCurve:
    """Figures of a :func:`triangle_test` run. t [s], X_ref, X [m]; ``system`` gives the areas
    and pressures of eq (5)."""
    stroke = system.main_stage.max_stroke
    Q = load_flow(X, system)
    rated = float(load_flow(np.array([stroke]), system)[0])
    _, t_top, t_bottom, t_top2, _ = test.times
    c_dn, q_dn = _branch(t, X_ref, Q, t_top, t_bottom)
    c_up, q_up = _branch(t, X_ref, Q, t_bottom, t_top2)

    # hysteresis: command difference between branches at equal flow (5-95 % of rated flow)
    levels = np.linspace(-0.95 * rated, 0.95 * rated, 381)
    cu = _command_at_flow(c_up, q_up, levels)
    cd = _command_at_flow(c_dn, q_dn, levels)
    dc = np.abs(cu - cd)
    hysteresis = float(np.nanmax(dc) / stroke * 100.0) if np.isfinite(dc).any() else math.nan

    # normal flow curve: mid-points of the branches at equal command
    grid = np.linspace(-stroke, stroke, 401)
    order_u, order_d = np.argsort(c_up), np.argsort(c_dn)
    qu = np.interp(grid, c_up[order_u], q_up[order_u])
    qd = np.interp(grid, c_dn[order_d], q_dn[order_d])
    qn = 0.5 * (qu + qd)

    def slope(lo, hi):
        sel = (np.abs(grid) >= lo * stroke - 1e-15) & (np.abs(grid) <= hi * stroke + 1e-15)
        return float(np.polyfit(grid[sel], qn[sel], 1)[0])

    def through_origin(sign):
        sel = (sign * grid >= 0.05 * stroke) & (sign * grid <= 0.95 * stroke)
        g, q = grid[sel], qn[sel]
        return float(np.dot(g, q) / np.dot(g, g))

    k_null = slope(0.0, 0.05)
    sel_p = (grid >= 0.4 * stroke) & (grid <= 0.6 * stroke)
    sel_n = (grid <= -0.4 * stroke) & (grid >= -0.6 * stroke)
    k_mid = 0.5 * (
        float(np.polyfit(grid[sel_p], qn[sel_p], 1)[0]) + float(np.polyfit(grid[sel_n], qn[sel_n], 1)[0])
    )
    kp, kn = through_origin(1.0), through_origin(-1.0)
    line = np.where(grid >= 0, kp * grid, kn * grid)
    linearity = float(np.max(np.abs(qn - line)) / rated * 100.0)
    symmetry = float(abs(kp - kn) / max(abs(kp), abs(kn)) * 100.0)
    threshold = _threshold(t, X_ref, X, t_top, [(t_top, 1.0), (t_bottom, -1.0), (t_top2, 1.0)], stroke)
    return FlowCurve(k_null, k_mid, kp, kn, linearity, symmetry, hysteresis, threshold, rated)
