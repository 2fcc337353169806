"""The simplified design model, Section 4 of [1]: eqs (27)–(30) and (34), plus eq (5) and the
null leakage of eqs (11), (14), (16).

The operating point is the spool at X = X_max/2 moving at v_max with the right piezo-valve
fully open (x = x_max); inertia, compressibility and leakage are neglected. Every function is
plain numpy and broadcasts its arguments; every quantity is SI.

Structure used by the sweep and the optimiser: p_l, p_r and (q_v,r)_max depend on A_r0 only,
and x_max = h(A_r0)/d with h = (q_v,r)_max / (C_D·π·sqrt(2·(p_r − p_T)/ρ_0)).

References
----------
.. [1] P. Tamburrano et al., Energies 13(9) 2267, 2020. doi:10.3390/en13092267
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "spool_load_eq27",
    "p_l_eq28",
    "p_r_eq27",
    "qvr_max_eq30",
    "x_max_eq29",
    "gap_coefficient",
    "F_flow0_eq18",
    "x0_failsafe_eq34",
    "x0_minimum_eq32",
    "Q_max_eq5",
    "q_null_eq11_14_16",
    "p_null_eq11_14_16",
    "valve_area_eq15_16",
    "bouc_wen_remnant_eq24",
    "null_float_eq11_14_18",
    "A_r0_no_operating_point",
]


def spool_load_eq27(C_D, b, X_max, p_P, p_T, theta, C, v_max):
    r"""Force the pilot pressure difference must overcome, from eq (27) [N].

    .. math:: \Delta F = C_D^2\, b\, X_{max}\,(p_P - p_T)\cos\theta + C\, v_{max}

    The first term is the flow force of eqs (2), (5) at X = X_max/2 with both metering edges
    open (2·C_D²·b·X_max/2·(p_P − p_T)·cos θ), the second the viscous damping.

    Parameters
    ----------
    C_D : discharge coefficient [-]
    b : slot width [m]
    X_max : spool stroke [m]
    p_P, p_T : supply and tank pressure [Pa]
    theta : jet angle [rad]
    C : spool damping [N s/m]
    v_max : spool velocity [m/s]
    """
    return C_D**2 * b * X_max * (p_P - p_T) * np.cos(theta) + C * v_max


def p_l_eq28(A_r0, v_max, A_s, p_P, rho_0, C_D):
    r"""Left pilot pressure p_l [Pa], eq (28): the left fixed orifice feeds the growing chamber.

    .. math:: C_D A_{r0}\sqrt{2(p_P - p_l)/\rho_0} = v_{max} A_s
              \;\Rightarrow\; p_l = p_P - \frac{\rho_0}{2}\left(\frac{v_{max}A_s}{C_D A_{r0}}\right)^2

    Parameters
    ----------
    A_r0 : fixed-orifice area [m^2]
    v_max : spool velocity [m/s]
    A_s : spool end area [m^2]
    p_P : supply pressure [Pa]
    rho_0 : oil density [kg/m^3]
    C_D : discharge coefficient [-]
    """
    u = v_max * A_s / (C_D * A_r0)
    return p_P - 0.5 * rho_0 * u * u


def p_r_eq27(p_l, delta_F, A_s):
    r"""Right pilot pressure p_r [Pa], eq (27): (p_l − p_r)·A_s = ΔF.

    Parameters
    ----------
    p_l : left pilot pressure [Pa]
    delta_F : flow force plus damping, :func:`spool_load_eq27` [N]
    A_s : spool end area [m^2]
    """
    return p_l - delta_F / A_s


def qvr_max_eq30(A_r0, p_r, v_max, A_s, p_P, rho_0, C_D):
    r"""Largest flow through the open right piezo-valve (q_v,r)_max [m^3/s], eq (30).

    .. math:: (q_{v,r})_{max} = v_{max}A_s + C_D A_{r0}\sqrt{2(p_P - p_r)/\rho_0}

    Parameters
    ----------
    A_r0 : fixed-orifice area [m^2]
    p_r : right pilot pressure [Pa]
    v_max, A_s, p_P, rho_0, C_D : as in :func:`p_l_eq28`
    """
    return v_max * A_s + C_D * A_r0 * np.sqrt(2.0 * (p_P - p_r) / rho_0)


def gap_coefficient(qvr_max, p_r, p_T, rho_0, C_D):
    r"""h = x_max·d [m^2], from eq (29): the part of x_max that depends on A_r0 only.

    .. math:: h = \frac{(q_{v,r})_{max}}{C_D\,\pi\sqrt{2(p_r - p_T)/\rho_0}}

    Where p_r <= p_T there is no real operating point; the result is ``inf`` there (the caller
    marks such a design infeasible by the ``operating_point`` test, never by this number).
    """
    dp = np.asarray(p_r - p_T, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(
            dp > 0.0, qvr_max / (C_D * np.pi * np.sqrt(np.where(dp > 0.0, 2.0 * dp / rho_0, 1.0))), np.inf
        )


def x_max_eq29(qvr_max, d, p_r, p_T, rho_0, C_D):
    r"""Opening of the right piezo-valve that passes (q_v,r)_max [m], eq (29).

    .. math:: x_{max} = \frac{(q_{v,r})_{max}}{C_D\,\pi d\sqrt{2(p_r - p_T)/\rho_0}}

    Parameters
    ----------
    qvr_max : flow through the open valve, eq (30) [m^3/s]
    d : nozzle diameter [m]
    p_r, p_T : right pilot and tank pressure [Pa]
    rho_0 : oil density [kg/m^3]
    C_D : discharge coefficient [-]
    """
    return gap_coefficient(qvr_max, p_r, p_T, rho_0, C_D) / d


def F_flow0_eq18(d, p_P, p_T):
    r"""Pressure force on the closed piezo-valve [N], eq (18) at x = 0 with p = p_P.

    .. math:: F_{flow,0} = \frac{\pi d^2}{4}(p_P - p_T)

    Parameters
    ----------
    d : nozzle diameter [m]
    p_P, p_T : supply and tank pressure [Pa]
    """
    return 0.25 * np.pi * d * d * (p_P - p_T)


def x0_failsafe_eq34(d, k_rb, p_P, p_T, factor=1.2):
    r"""Fail-safe pre-compression [m], eq (34): shut with no voltage, with margin for hysteresis.

    .. math:: x_0 = 1.2\,\frac{\pi d^2}{4}\frac{p_P - p_T}{k_{rb}}

    Parameters
    ----------
    d : nozzle diameter [m]
    k_rb : bender stiffness [N/m]
    p_P, p_T : supply and tank pressure [Pa]
    factor : safety factor of eq (34), 1.2 in [1] [-]
    """
    return factor * F_flow0_eq18(d, p_P, p_T) / k_rb


def x0_minimum_eq32(d, F_b_max, k_rb, p_P, p_T):
    r"""Smallest x0 >= 0 that satisfies eq (32) [m].

    .. math:: x_0 = \max\left(0, \frac{\pi d^2/4\,(p_P - p_T) - F_{b,max}}{k_{rb}}\right)
    """
    return np.maximum(0.0, (F_flow0_eq18(d, p_P, p_T) - F_b_max) / k_rb)


def Q_max_eq5(C_D, b, X_max, p_P, p_T, rho_0):
    r"""Main-stage flow at full stroke with A and B joined [m^3/s], eq (5) with eq (3).

    .. math:: Q_{max} = C_D\, b X_{max}\sqrt{2\Delta p/\rho_0},\quad \Delta p = (p_P - p_T)/2
    """
    return C_D * b * X_max * np.sqrt((p_P - p_T) / rho_0)


def p_null_eq11_14_16(A_r0, A_lv, p_P, p_T):
    r"""Pilot pressure at null [Pa]: fixed orifice (11) against the roughness leakage (14), (16).

    Both orifices turbulent with the same C_D; equal flows give

    .. math:: p = \frac{A_{r0}^2 p_P + A_{l,v}^2 p_T}{A_{r0}^2 + A_{l,v}^2}
    """
    a2, l2 = A_r0 * A_r0, A_lv * A_lv
    return (a2 * p_P + l2 * p_T) / (a2 + l2)


def q_null_eq11_14_16(A_r0, d, r, p_P, p_T, rho_0, C_D):
    r"""Piezo leakage at null, per valve [m^3/s]: eqs (11), (14), (16) balanced with x = 0.

    .. math:: q = \frac{C_D A_{r0} A_{l,v}}{\sqrt{A_{r0}^2 + A_{l,v}^2}}\sqrt{2(p_P - p_T)/\rho_0},
              \quad A_{l,v} = \pi d r

    Parameters
    ----------
    A_r0 : fixed-orifice area [m^2]
    d : nozzle diameter [m]
    r : surface roughness of the seat, eq (16) [m]
    p_P, p_T : supply and tank pressure [Pa]
    rho_0 : oil density [kg/m^3]
    C_D : discharge coefficient [-]
    """
    A_lv = np.pi * d * r
    return C_D * A_r0 * A_lv / np.sqrt(A_r0 * A_r0 + A_lv * A_lv) * np.sqrt(2.0 * (p_P - p_T) / rho_0)


def A_r0_no_operating_point(delta_F, v_max, A_s, p_P, p_T, rho_0, C_D):
    r"""The A_r0 [m^2] below which p_r <= p_T (no real operating point), from eqs (27), (28).

    .. math:: A_{r0}^* = \frac{v_{max} A_s}{C_D}\sqrt{\frac{\rho_0}{2\,(p_P - p_T - \Delta F/A_s)}}
    """
    return v_max * A_s / C_D * np.sqrt(rho_0 / (2.0 * (p_P - p_T - delta_F / A_s)))


def valve_area_eq15_16(x, d, r, bore_exponent=16.0):
    r"""Piezo-valve orifice area [m^2], eqs (15)-(16) with the nozzle bore as upper limit.

    The full model's default ('sum' join, bore limit on): curtain area
    A_c = π d (max(x, 0) + r), bounded by the bore A_n = π d²/4 through the p-norm smooth
    minimum

    .. math:: A = A_c\,\left(1 + (A_c/A_n)^p\right)^{-1/p}

    never above min(A_c, A_n) and at most 2^(-1/p) below it (4.2 % for p = 16, where
    A_c = A_n); ``bore_exponent`` p <= 0 gives A_c (no bore limit). Same formula as
    :func:`explorer.physics.transient.model.valve_area`.

    Parameters
    ----------
    x : opening (gap between closure member and nozzle tip) [m]
    d : nozzle diameter [m]
    r : seat roughness, eq (16) [m]
    bore_exponent : p of the smooth minimum [-]
    """
    Ac = np.pi * d * (np.maximum(x, 0.0) + r)
    if bore_exponent <= 0:
        return Ac
    An = 0.25 * np.pi * d * d
    if bore_exponent == 16.0:  # the default: four squarings instead of a float power (speed)
        q = Ac / An
        q = q * q
        q = q * q
        q = q * q
        return Ac / np.sqrt(np.sqrt(np.sqrt(np.sqrt(1.0 + q * q))))
    return Ac * (1.0 + (Ac / An) ** bore_exponent) ** (-1.0 / bore_exponent)


def bouc_wen_remnant_eq24(alpha_dv, beta, delta, V_swing, cycles=3, n_steps=2000):
    r"""Bouc-Wen voltage n [V] left at V_amp = 0 after ``cycles`` drives 0 -> V_swing -> 0, eq (24).

    .. math:: \frac{dn}{dt} = \alpha d_v \dot V - \beta |\dot V| n - \delta \dot V |n|

    integrated in V (rate-independent) from the virgin state n = 0 with ``n_steps`` explicit
    steps per ramp (2000: converged to 1e-3 V for the default coefficients). The returned n
    is negative for a positive swing: the remnant blocking force K_dv·(0 − n) = K_dv·|n| of
    eq (23) pushes the valve open at null.

    Parameters
    ----------
    alpha_dv : product α·d_v [-]
    beta, delta : [1/V]
    V_swing : largest amplifier voltage of the drive [V]
    cycles : number of drives (3: the cyclic step tests' default repeats)
    """
    up = np.linspace(0.0, V_swing, n_steps + 1)
    dV = np.diff(np.r_[up, up[::-1][1:]])
    n = 0.0
    for _ in range(int(cycles)):
        for dv in dV:
            n += alpha_dv * dv - beta * abs(dv) * n - delta * dv * abs(n)
    return n


def null_float_eq11_14_18(
    A_r0, d, r, k_rb, x0, F_remnant, x_max, p_P, p_T, rho_0, C_D, bore_exponent=16.0, iterations=32
):
    r"""Opening [m] and leakage per valve [m^3/s] of a piezo-valve at null: the force balance of
    eqs (17)-(18) at rest with the orifice balance (11), (14), (16).

    At rest (no drive, ẋ = 0) the closure member floats off its seat where

    .. math:: k_{rb}(x + x_0) = (p(x) - p_T)\frac{\pi d^2}{4} + F_{rem},\qquad
              p(x) - p_T = (p_P - p_T)\frac{A_{r0}^2}{A_{r0}^2 + A_v(x)^2}

    (fixed orifice (11) in series with the valve (14) of area A_v(x), :func:`valve_area_eq15_16`,
    both turbulent with one C_D; F_rem the hysteresis remnant force K_dv·|n| of eqs (23)-(24)).
    The right side falls and the left rises with x, so there is one root: x = 0 (seated,
    leakage through the roughness area π d r of eq 16) when k_rb x0 >= (p(0) − p_T) π d²/4
    + F_rem, x = x_max (at the upper stop) when the balance lies beyond it, else the root
    by bisection (``iterations`` halvings of [0, min(x_max, x_bound)], x_bound the opening
    where the spring alone balances the largest pressure force: 32 halvings resolve it to
    2.3e-10 of the bracket, below 1e-14 m), on the floating designs only. Vectorised: every argument broadcasts.

    Returns (x_null [m], q_null [m^3/s]); NaN where an input is NaN. x_max NaN (no operating
    point) leaves the opening bounded by x_bound only.
    """
    A_r0, d, r, k_rb, x0, F_rem, x_max = np.broadcast_arrays(
        *(np.asarray(v, dtype=float) for v in (A_r0, d, r, k_rb, x0, F_remnant, x_max))
    )
    dP = p_P - p_T
    An = 0.25 * np.pi * d * d
    a2 = A_r0 * A_r0

    def excess(x):
        Av = valve_area_eq15_16(x, d, r, bore_exponent)
        return dP * a2 / (a2 + Av * Av) * An + F_rem - k_rb * (x + x0)

    with np.errstate(invalid="ignore", divide="ignore"):
        bound = np.maximum((dP * An + F_rem) / k_rb - x0, 0.0)
        hi_all = np.where(np.isfinite(x_max), np.minimum(x_max, bound), bound)
        e0 = excess(np.zeros_like(hi_all))
        x = np.zeros_like(hi_all)
        floats = e0 > 0.0
        if floats.any():  # bisection on the floating designs only (a seated one needs none)
            sub = (
                d[floats],
                r[floats],
                A_r0[floats],
                An[floats],
                a2[floats],
                F_rem[floats],
                k_rb[floats],
                x0[floats],
            )
            ds, rs, _, Ans, a2s, Fs, ks, x0s = sub

            def excess_s(xx):
                Av = valve_area_eq15_16(xx, ds, rs, bore_exponent)
                return dP * a2s / (a2s + Av * Av) * Ans + Fs - ks * (xx + x0s)

            hi = hi_all[floats]
            lo = np.zeros_like(hi)
            at_stop = excess_s(hi) > 0.0
            for _ in range(int(iterations)):
                mid = 0.5 * (lo + hi)
                up = excess_s(mid) > 0.0
                lo = np.where(up, mid, lo)
                hi = np.where(up, hi, mid)
            x[floats] = np.where(at_stop, hi, 0.5 * (lo + hi))
        Av = valve_area_eq15_16(x, d, r, bore_exponent)
        q = C_D * A_r0 * Av / np.sqrt(a2 + Av * Av) * np.sqrt(2.0 * dP / rho_0)
        bad = ~np.isfinite(e0)
        return np.where(bad, np.nan, x), np.where(bad, np.nan, q)
