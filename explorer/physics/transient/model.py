"""Right-hand side of the full transient model, eqs (1)-(26) of [1], compiled with numba.

State vector ``y`` (SI; ``STATES`` holds name, unit, nominal scale, equation):

====  =========  =========  ==========================================================
 idx   name       unit       meaning
====  =========  =========  ==========================================================
  0    X          m          main spool position, > 0 to the right, eq (1)
  1    v          m/s        main spool velocity dX/dt
  2    p_l        Pa (abs)   left pilot node: pilot chamber V0 + left spool end, eqs (6)-(13)
  3    p_r        Pa (abs)   right pilot node
  4    x_l        m          left closure-member gap to the nozzle seat, eq (17)
  5    w_l        m/s        its velocity
  6    x_r        m          right gap
  7    w_r        m/s        its velocity
  8    Va_l       V          left amplifier output, eq (21)
  9    Wa_l       V/s        left amplifier rate state (dVa/dt before the slew limit)
 10    Va_r       V          right amplifier output
 11    Wa_r       V/s        right amplifier rate state
 12    n_l        V          left Bouc-Wen hysteresis voltage, eq (24)
 13    n_r        V          right Bouc-Wen hysteresis voltage
 14    I_e        m*s        integral of the error e = X - X_ref, eq (25)
 15    z_e        m          derivative-filter state: D = K_D N (e - z_e), dz_e/dt = N (e - z_e)
 16    V0_l       m^3        volume through the left fixed orifice since t = 0 (at rho0)
 17    Vv_l       m^3        volume through the left piezo-valve since t = 0
 18    V0_r       m^3        volume through the right fixed orifice
 19    Vv_r       m^3        volume through the right piezo-valve
====  =========  =========  ==========================================================

States 16-19 are quadratures: they feed nothing back and serve the mass balance and the
consumption metrics.

Each pilot node is one pressure: the pilot chamber V0 and the spool-end chamber on that
side, V = V0 + V_dead +- A_s X (+ left), eqs (7), (9), (10), (12). With
``compressibility = mass`` (default) the node obeys d(rho V)/dt = rho0 (q0 - qv) with the
mixture density rho(p) of eq (8), which is eqs (6) and (12) with E = rho0/(d rho/dp);
with ``eq13`` it obeys dp/dt = E(p)/V (q0 - qv - dV/dt) with E(p) of eq (13).

Piezo-valve area (eqs 15-16): the curtain area pi d (x + r), limited smoothly by the nozzle
bore pi d^2/4 (p-norm smooth minimum, :func:`valve_area`; ``pilot.bore_limit``).

Orifices (eqs 5, 11, 14): q = C_D A sqrt(2/rho0) dp / (dp^2 + p_cr^2)^(1/4), the turbulent
law for |dp| >> p_cr and laminar (linear) below. p_cr = rho0/2 (Re_cr nu/(C_D D_H))^2 with
D_H = sqrt(4 A/pi), i.e. p_cr = K/A (Simscape's rule), unless a fixed transition pressure
is given.

Flow force (eq 2 with 3-5): 2 C_D^2 (p_P - p_T) cos(theta) (A_+ - A_-), where A_+ is the area
of the edges opened by X > 0 and A_- that of the other pair; the leakage areas of eq (4)
cancel at X = 0, so the force is continuous and recentring. With the 'sum' join it is
exactly 2 C_D^2 (p_P - p_T) cos(theta) b X, eq (2) for X != 0 and 0 at X = 0.

Stops (eqs 19-20 and the spool end stop) are penalty springs with dampers whose force is
never adhesive: max(0, K pen + C dpen/dt).

Controller (eqs 25-26) with the structure options of ``Controller.structure``: 'pi' drops the
derivative term; '+ci' weights the integrator's rate e by q/(1 + q), q = (e/e_I)^4 (frozen, or
bled at lambda_I, inside |e| < e_I) and stops it while the output saturates or the valve it
opens sits on its open stop; '+dbc' adds to both amplifier inputs the offset g V_db/K_a that
brings each bender to g of the voltage V_db that cracks its seat at null (computed from the
design in ``TransientSystem.compensation_offset``). Default 'pid': eq (25) as printed.

Amplifier (eqs 21-22): W' = omega_n^2 (K_a Vc - Va) - 2 xi omega_n W, Va' = clip(W, +-I_max/Cap),
held at +-V_max. Hysteresis (eq 24) is driven by the actual Va'.

References
----------
.. [1] P. Tamburrano et al., Energies 13(9) 2267, 2020. doi:10.3390/en13092267
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = [
    "STATES",
    "AUX",
    "NY",
    "NAUX",
    "NP",
    "N_DYNAMIC",
    "DEPENDS",
    "rhs",
    "orifice_flow",
    "pcr_constant",
    "jacobian_pattern",
    "column_groups",
    "valve_area",
]

# --- state indices -------------------------------------------------------------------
IX, IV, IPL, IPR, IXL, IWL, IXR, IWR = 0, 1, 2, 3, 4, 5, 6, 7
IVAL, IWAL, IVAR, IWAR, INL, INR, IIE, IZE = 8, 9, 10, 11, 12, 13, 14, 15
IQ0L, IQVL, IQ0R, IQVR = 16, 17, 18, 19
NY = 20
#: states 0..N_DYNAMIC-1 feed back; the rest are quadratures (zero Jacobian columns)
N_DYNAMIC = 16

#: structural sparsity of the Jacobian: row (a state's derivative) -> the states it depends
#: on, read off :func:`rhs` (a test checks it against a finite-difference Jacobian).
DEPENDS = {
    IX: (IV,),
    IV: (IX, IV, IPL, IPR),
    IPL: (IPL, IX, IV, IXL),
    IPR: (IPR, IX, IV, IXR),
    IXL: (IWL,),
    IWL: (IXL, IWL, IPL, IVAL, INL),
    IXR: (IWR,),
    IWR: (IXR, IWR, IPR, IVAR, INR),
    IVAL: (IWAL, IVAL),
    IWAL: (IVAL, IWAL, IX, IIE, IZE),
    IVAR: (IWAR, IVAR),
    IWAR: (IVAR, IWAR, IX, IIE, IZE),
    INL: (IWAL, IVAL, INL),
    INR: (IWAR, IVAR, INR),
    IIE: (IX, IIE, IZE),
    IZE: (IX, IZE),
    IQ0L: (IPL,),
    IQVL: (IPL, IXL),
    IQ0R: (IPR,),
    IQVR: (IPR, IXR),
}

#: (name, SI unit, nominal-scale key, meaning); the scale key names an entry of
#: :func:`explorer.physics.transient.system.state_scales`, used for the absolute tolerance.
STATES = (
    ("X", "m", "X_max", "main spool position, eq (1)"),
    ("v", "m/s", "v_max", "main spool velocity"),
    ("p_l", "Pa", "p_P", "left pilot-node pressure (absolute), eqs (6)-(13)"),
    ("p_r", "Pa", "p_P", "right pilot-node pressure (absolute)"),
    ("x_l", "m", "x_max", "left closure-member gap, eq (17)"),
    ("w_l", "m/s", "w_ref", "left closure-member velocity"),
    ("x_r", "m", "x_max", "right closure-member gap"),
    ("w_r", "m/s", "w_ref", "right closure-member velocity"),
    ("Va_l", "V", "V_max", "left amplifier output, eq (21)"),
    ("Wa_l", "V/s", "W_ref", "left amplifier rate state"),
    ("Va_r", "V", "V_max", "right amplifier output"),
    ("Wa_r", "V/s", "W_ref", "right amplifier rate state"),
    ("n_l", "V", "n_ref", "left Bouc-Wen voltage, eq (24)"),
    ("n_r", "V", "n_ref", "right Bouc-Wen voltage"),
    ("I_e", "m*s", "I_ref", "integral of the error, eq (25)"),
    ("z_e", "m", "X_max", "derivative-filter state"),
    ("V0_l", "m^3", "Q_ref", "volume through the left fixed orifice"),
    ("Vv_l", "m^3", "Q_ref", "volume through the left piezo-valve"),
    ("V0_r", "m^3", "Q_ref", "volume through the right fixed orifice"),
    ("Vv_r", "m^3", "Q_ref", "volume through the right piezo-valve"),
)

# --- auxiliary outputs (written by rhs into ``aux``) ------------------------------------
A_XREF, A_E, A_U, A_UNSAT, A_VCL, A_VCR = 0, 1, 2, 3, 4, 5
A_Q0L, A_QVL, A_Q0R, A_QVR, A_FFLOW, A_QMAIN = 6, 7, 8, 9, 10, 11
A_FBL, A_FBR, A_DVAL, A_DVAR, A_FSTOPS, A_ML, A_MR = 12, 13, 14, 15, 16, 17, 18
A_FFRBL, A_FFRBR, A_VOLL, A_VOLR = 19, 20, 21, 22
NAUX = 23
AUX = (
    ("X_ref", "m", "demand"),
    ("e", "m", "error X - X_ref, eq (25)"),
    ("u", "V", "PID output after saturation, eq (25)"),
    ("u_unsat", "V", "PID output before saturation"),
    ("Vc_l", "V", "left amplifier input, eq (26)"),
    ("Vc_r", "V", "right amplifier input, eq (26)"),
    ("q0_l", "m^3/s", "left fixed-orifice flow, eq (11)"),
    ("qv_l", "m^3/s", "left piezo-valve flow, eq (14)"),
    ("q0_r", "m^3/s", "right fixed-orifice flow"),
    ("qv_r", "m^3/s", "right piezo-valve flow"),
    ("F_flow", "N", "flow force on the spool (opposes X), eq (2)"),
    ("Q_main", "m^3/s", "main-stage flow P->A (= B->T), eq (5)"),
    ("F_b_l", "N", "left blocking force, eq (23)"),
    ("F_b_r", "N", "right blocking force"),
    ("dVa_l", "V/s", "left amplifier slope after the slew limit, eq (22)"),
    ("dVa_r", "V/s", "right amplifier slope"),
    ("F_stop_s", "N", "spool end-stop force"),
    ("m_l", "m^3", "oil in the left node as volume at rho0: V/D(p), eq (8)"),
    ("m_r", "m^3", "oil in the right node"),
    ("F_frb_l", "N", "pressure force on the left closure member, eq (18)"),
    ("F_frb_r", "N", "pressure force on the right closure member"),
    ("V_l", "m^3", "left node volume V0 + V_dead + A_s X"),
    ("V_r", "m^3", "right node volume V0 + V_dead - A_s X"),
)

# --- parameter indices --------------------------------------------------------------
(
    P_PP,
    P_PT,
    P_RHO0,
    P_CD,
    P_E0,
    P_EPS,
    P_GAMMA,
    P_P0,
    P_NU,
    P_AS,
    P_B,
    P_XMS,
    P_M,
    P_C,
    P_CLR,
    P_COST,
    P_VDEAD,
    P_AR0,
    P_DN,
    P_X0,
    P_XMAXV,
    P_XMINV,
    P_M0,
    P_CRB,
    P_KRB,
    P_KSTOP,
    P_CSTOP,
    P_R,
    P_V0,
    P_KDV,
    P_BWA,
    P_BWB,
    P_BWD,
    P_HYST,
    P_PCRK,
    P_PCR0,
    P_JOIN,
    P_COMP,
    P_SSTOP,
    P_KSS,
    P_CSS,
    P_WN,
    P_XI,
    P_KA,
    P_SLEW,
    P_VMAX,
    P_KP,
    P_KI,
    P_KD,
    P_UMAX,
    P_NF,
    P_AW,
    P_SPLIT,
    P_ES,
    P_US,
    P_PFLOOR,
    P_ANNULUS,
    P_BORE,
    P_NODERIV,
    P_CI,
    P_EBAND,
    P_BLEED,
    P_VOFF,
) = range(63)
NP = 63

# demand kinds (dem[0]); see explorer.physics.transient.benches
DEM_LINEAR, DEM_STEPS, DEM_SINE = 0, 1, 2


def jacobian_pattern() -> np.ndarray:
    """Boolean (NY, NY) structural sparsity of d(rhs)/dy from ``DEPENDS``."""
    pat = np.zeros((NY, NY), dtype=bool)
    for row, cols in DEPENDS.items():
        pat[row, list(cols)] = True
    return pat


def column_groups(pattern=None):
    """Greedy colouring of the Jacobian columns (Curtis-Powell-Reid): columns that share no
    row are perturbed together in one finite-difference evaluation.

    Returns (col_ptr, row_idx, grp_ptr, grp_cols) int64 arrays: the rows of column j are
    row_idx[col_ptr[j]:col_ptr[j+1]]; the columns of group g are grp_cols[grp_ptr[g]:grp_ptr[g+1]].
    Only the N_DYNAMIC leading columns are coloured (the others are zero).
    """
    pat = jacobian_pattern() if pattern is None else pattern
    col_ptr = [0]
    row_idx = []
    for j in range(NY):
        rows = np.nonzero(pat[:, j])[0].tolist() if j < N_DYNAMIC else []
        row_idx += rows
        col_ptr.append(len(row_idx))
    groups: list[list[int]] = []
    used: list[set] = []
    for j in range(N_DYNAMIC):
        rows = set(np.nonzero(pat[:, j])[0].tolist())
        for g, u in zip(groups, used):
            if not (rows & u):
                g.append(j)
                u |= rows
                break
        else:
            groups.append([j])
            used.append(set(rows))
    grp_ptr = [0]
    grp_cols = []
    for g in groups:
        grp_cols += g
        grp_ptr.append(len(grp_cols))
    as64 = lambda a: np.asarray(a, dtype=np.int64)  # noqa: E731
    return as64(col_ptr), as64(row_idx), as64(grp_ptr), as64(grp_cols)


def pcr_constant(rho0, nu, C_D, Re_cr):
    """K [Pa*m^2] of the transition pressure p_cr = K/A of an orifice of area A [m^2].

    p_cr = rho0/2 * (Re_cr*nu/(C_D*D_H))^2 with D_H = sqrt(4A/pi) (Simscape's orifice rule),
    so K = rho0/2 * (Re_cr*nu/C_D)^2 * pi/4. rho0 [kg/m^3], nu [m^2/s], C_D [-], Re_cr [-].
    """
    return 0.5 * rho0 * (Re_cr * nu / C_D) ** 2 * math.pi / 4.0


@njit(cache=True)
def orifice_flow(C_D, A, dp, p_cr, rho0):
    """Orifice flow [m^3/s] with a laminar region, eqs (5), (11), (14) of [1].

    q = C_D*A*sqrt(2/rho0) * dp / (dp^2 + p_cr^2)^(1/4): sign(dp)*C_D*A*sqrt(2|dp|/rho0) for
    |dp| >> p_cr, linear in dp for |dp| << p_cr. A [m^2], dp [Pa], p_cr [Pa], rho0 [kg/m^3].
    """
    return C_D * A * math.sqrt(2.0 / rho0) * dp / math.sqrt(math.sqrt(dp * dp + p_cr * p_cr))


@njit(cache=True, inline="always")
def valve_area(gap, d, r, join_max, bore_exponent):
    """Piezo-valve orifice area [m^2], eqs (15)-(16) with the nozzle bore as upper limit.

    Curtain area A_c = pi d (gap + r) ('sum' join) or pi d max(gap, r) ('max' join); gap [m]
    >= 0, d, r [m]. With ``bore_exponent`` p > 0 the area is the smooth minimum of A_c and the
    bore area A_n = pi d^2/4, the p-norm A = A_c (1 + (A_c/A_n)^p)^(-1/p): never above
    min(A_c, A_n), at most 2^(-1/p) below it (where A_c = A_n: 4.2 % for p = 16) and within
    (1/p)(A_c/A_n)^p of A_c below the bore (3e-12 at the paper's x_max, A_c/A_n = 0.22).
    p <= 0: no bore limit (A = A_c, the paper's eq 15 read literally).
    """
    if join_max:
        Ac = math.pi * d * max(gap, r)
    else:
        Ac = math.pi * d * (gap + r)
    if bore_exponent > 0.0:
        r = Ac / (0.25 * math.pi * d * d)
        m, e = math.frexp(bore_exponent)
        if m == 0.5 and 1 <= e <= 7:
            # p = 2^k (the default 16): k squarings and k square roots, the same function as the
            # two powers below to rounding, at a quarter of the right-hand side's cost
            for _k in range(e - 1):
                r = r * r
            s = 1.0 + r
            for _k in range(e - 1):
                s = math.sqrt(s)
            return Ac / s
        return Ac * (1.0 + r**bore_exponent) ** (-1.0 / bore_exponent)
    return Ac


@njit(cache=True)
def demand(t, dem):
    """Spool position demand X_ref(t) [m] from the packed demand array ``dem``."""
    kind = int(dem[0])
    if kind == DEM_SINE:
        # dem = [kind, amplitude, frequency, offset, t_start(, t_stop)]: the sine runs on
        # (t_start, t_stop), the demand is the offset before and after
        ts = dem[4]
        if t <= ts or (dem.size > 5 and t >= dem[5]):
            return dem[3]
        return dem[3] + dem[1] * math.sin(2.0 * math.pi * dem[2] * (t - ts))
    n = int(dem[1])
    # dem = [kind, n, 0, 0, t_0..t_{n-1}, x_0..x_{n-1}]
    i = np.searchsorted(dem[4 : 4 + n], t, side="right") - 1
    if i < 0:
        return dem[4 + n]
    if kind == DEM_STEPS or i >= n - 1:
        return dem[4 + n + i]
    t0 = dem[4 + i]
    t1 = dem[5 + i]
    x0 = dem[4 + n + i]
    x1 = dem[5 + n + i]
    return x0 + (x1 - x0) * (t - t0) / (t1 - t0)


@njit(cache=True, inline="always")
def amplifier(Va, W, n, Vc, wn, two_xi_wn, Ka, slew, vmax, hyst, adv, bwb, bwd, Kdv):
    """One amplifier and its bender's hysteresis, eqs (21)-(24): (dW/dt, dV_amp/dt, dn/dt, F_b, s).

    The second-order low pass (21) as V_amp' = s, W' = wn^2 (K_a V_c - V_amp) - 2 xi wn W, with
    s = W clipped to the slew limit (22) and held at 0 against the +-V_max clamp; F_b of (23)
    with the Bouc-Wen state n [V] of (24)."""
    dW = wn * wn * (Ka * Vc - Va) - two_xi_wn * W
    s = min(max(W, -slew), slew)
    if (Va >= vmax and s > 0.0) or (Va <= -vmax and s < 0.0):
        s = 0.0
    if hyst:
        return dW, s, adv * s - bwb * abs(s) * n - bwd * s * abs(n), Kdv * (Va - n), s
    return dW, s, 0.0, Kdv * Va, s


@njit(cache=True, inline="always")
def chamber(p, q_net, dV, V, E0, eps, gam, p0, pfloor, mass_law):
    """dp/dt [Pa/s] of one pilot node of volume V (eqs 6-13) and D = rho0/rho(p) of eq (8).

    ``mass_law``: d(rho V)/dt = rho0 q_net with rho(p) of eq (8); else dp/dt = E(p)/V (q_net - dV)
    with E(p) of eq (13)."""
    pe = max(p, pfloor)
    air = eps * (p0 / pe) ** (1.0 / gam)
    oil = (1.0 - eps) * math.exp(-(pe - p0) / E0)
    D = oil + air
    if mass_law:
        Dp = oil / E0 + air / (gam * pe)
        return (q_net * D * D - D * dV) / (V * Dp), D
    E = E0 * (1.0 + air) / (1.0 + air * E0 / (gam * pe))
    return E / V * (q_net - dV), D


@njit(cache=True, inline="always")
def bender(x, w, F, krb, x0, ks, cs, xmin, xmax, crb, m0):
    """Acceleration [m/s^2] of one ring bender and closure member, eqs (17)-(20): F = F_b + F_f,rb;
    the stops push only (never adhesive)."""
    Fst = 0.0
    if x < xmin:
        Fst = max(ks * (xmin - x) - cs * w, 0.0)
    elif x > xmax:
        Fst = min(ks * (xmax - x) - cs * w, 0.0)
    return (F - crb * w - krb * (x + x0) + Fst) / m0


@njit(cache=True, inline="always")
def piezo_valve_flows(xl, xr, pl, pr, prm):
    """Flows [m^3/s] out of the two pilot nodes (pressures pl, pr [Pa]) through their
    piezo-valves at the closure-member positions xl, xr [m], eqs (14)-(16): the curtain area
    of the gap above the seat (:func:`valve_area`) and its laminar transition pressure.

    The lines of :func:`rhs` that compute its ``qv_l``, ``qv_r``, for the metrics'
    outputs (:func:`explorer.physics.transient.system.simulate`), which need them without a
    whole right-hand side. rhs keeps its own copy: calling this from rhs, even inlined,
    measured 3-5 % slower integration (the compiled rhs is scheduled differently).
    ``test_the_metrics_outputs_are_the_full_auxiliary_historys_bit_for_bit`` holds the two
    equal bit for bit under every option that changes them."""
    dn = prm[P_DN]
    rough = prm[P_R]
    xminv = prm[P_XMINV]
    join_max = prm[P_JOIN] > 0.5
    pcr_fixed = prm[P_PCR0]
    pcrk = prm[P_PCRK]
    CD = prm[P_CD]
    pT = prm[P_PT]
    rho0 = prm[P_RHO0]
    gap_l = max(xl - xminv, 0.0)
    gap_r = max(xr - xminv, 0.0)
    Avl = valve_area(gap_l, dn, rough, join_max, prm[P_BORE])
    Avr = valve_area(gap_r, dn, rough, join_max, prm[P_BORE])
    if pcr_fixed > 0.0:
        pcrl = pcr_fixed
        pcrr = pcr_fixed
    elif prm[P_ANNULUS] > 0.5:
        pcrl = pcrk * math.pi * dn * dn / (Avl * Avl)
        pcrr = pcrk * math.pi * dn * dn / (Avr * Avr)
    else:
        pcrl = pcrk / Avl
        pcrr = pcrk / Avr
    return orifice_flow(CD, Avl, pl - pT, pcrl, rho0), orifice_flow(CD, Avr, pr - pT, pcrr, rho0)


@njit(cache=True, inline="always")
def main_stage_flow(X, prm):
    """Main-stage flow P->A [m^3/s] at the spool position X [m], eq (5), with the metering
    areas of eqs (3)-(4) under the study's join: the lines of :func:`rhs` that compute its
    ``Q_main``, for the metrics (see :func:`piezo_valve_flows`)."""
    b = prm[P_B]
    Al = b * prm[P_CLR]
    if prm[P_JOIN] > 0.5:
        Apos = max(b * max(X, 0.0), Al)
        Aneg = max(b * max(-X, 0.0), Al)
    else:
        Apos = b * max(X, 0.0) + Al
        Aneg = b * max(-X, 0.0) + Al
    return prm[P_CD] * max(Apos, Aneg) * math.sqrt((prm[P_PP] - prm[P_PT]) / prm[P_RHO0])


@njit(cache=True)
def rhs(t, y, prm, dem, dydt, aux):
    """dy/dt of the full model, eqs (1)-(26) of [1]; writes ``dydt`` (length NY) and the
    auxiliary outputs ``aux`` (length NAUX, see ``AUX``). All SI; see the module docstring."""
    pP = prm[P_PP]
    pT = prm[P_PT]
    rho0 = prm[P_RHO0]
    CD = prm[P_CD]
    join_max = prm[P_JOIN] > 0.5

    X = y[IX]
    v = y[IV]
    pl = y[IPL]
    pr = y[IPR]

    # ---- controller, eqs (25)-(26), with the structure options of Controller.structure
    Xref = demand(t, dem)
    e = X - Xref
    dfilt = prm[P_KD] * prm[P_NF] * (e - y[IZE])
    if prm[P_NODERIV] > 0.5:
        dfilt = 0.0  # structure 'pi'
    u_un = prm[P_KP] * e + prm[P_KI] * y[IIE] + dfilt
    umax = prm[P_UMAX]
    u = min(max(u_un, -umax), umax)
    dI = e
    if prm[P_CI] > 0.5:
        # conditional integration: rate e weighted by q/(1 + q), q = (e/e_I)^4 (frozen, or bled at
        # lambda_I, inside |e| < e_I), and stopped while the output saturates or the valve that u
        # opens sits on its open stop with the error driving it further. The stop is a switch on
        # x_l, x_r whose derivative is 0 away from it: DEPENDS leaves it out (the pattern of the
        # default structure, and so its Jacobian and results, stay as they were).
        q = e / prm[P_EBAND]
        q = q * q
        q = q * q
        w_int = q / (1.0 + q)
        dI = e * w_int - prm[P_BLEED] * y[IIE] * (1.0 - w_int)
        if e * u_un > 0.0:
            xmv = prm[P_XMAXV]
            if u != u_un or (u_un > 0.0 and y[IXL] >= xmv) or (u_un < 0.0 and y[IXR] >= xmv):
                dI = 0.0
    elif prm[P_AW] > 0.5 and u != u_un and e * u_un > 0.0:
        dI = 0.0
    dydt[IIE] = dI
    dydt[IZE] = prm[P_NF] * (e - y[IZE])
    if prm[P_SPLIT] < 0.5:
        wl = 0.5 * (1.0 + math.tanh(e / prm[P_ES]))
        Vcl = u * wl
        Vcr = -u * (1.0 - wl)
    else:
        root = math.sqrt(u * u + prm[P_US] * prm[P_US])
        Vcl = 0.5 * (u + root)
        Vcr = 0.5 * (root - u)
    voff = prm[P_VOFF]
    if voff > 0.0:
        # dead-band compensation: each amplifier input offset by g times the command that
        # brings its bender to the edge of cracking the seat at null (TransientSystem.compensation_offset)
        Vcl += voff
        Vcr += voff

    # ---- amplifiers (21)-(22) and hysteresis (24), both sides
    wn = prm[P_WN]
    two_xi_wn = 2.0 * prm[P_XI] * wn
    slew = prm[P_SLEW]
    vmax = prm[P_VMAX]
    Ka = prm[P_KA]
    adv = prm[P_BWA]
    bwb = prm[P_BWB]
    bwd = prm[P_BWD]
    hyst = prm[P_HYST] > 0.5
    Kdv = prm[P_KDV]

    dydt[IWAL], dydt[IVAL], dydt[INL], Fbl, sl = amplifier(
        y[IVAL], y[IWAL], y[INL], Vcl, wn, two_xi_wn, Ka, slew, vmax, hyst, adv, bwb, bwd, Kdv
    )
    dydt[IWAR], dydt[IVAR], dydt[INR], Fbr, sr = amplifier(
        y[IVAR], y[IWAR], y[INR], Vcr, wn, two_xi_wn, Ka, slew, vmax, hyst, adv, bwb, bwd, Kdv
    )

    # ---- orifices (11), (14)-(16)
    pcrk = prm[P_PCRK]
    pcr_fixed = prm[P_PCR0]  # > 0: one fixed transition pressure for every orifice
    Ar0 = prm[P_AR0]
    pcr0 = pcr_fixed if pcr_fixed > 0.0 else pcrk / Ar0
    q0l = orifice_flow(CD, Ar0, pP - pl, pcr0, rho0)
    q0r = orifice_flow(CD, Ar0, pP - pr, pcr0, rho0)

    dn = prm[P_DN]
    rough = prm[P_R]
    xminv = prm[P_XMINV]
    gap_l = max(y[IXL] - xminv, 0.0)
    gap_r = max(y[IXR] - xminv, 0.0)
    Avl = valve_area(gap_l, dn, rough, join_max, prm[P_BORE])
    Avr = valve_area(gap_r, dn, rough, join_max, prm[P_BORE])
    if pcr_fixed > 0.0:
        pcrl = pcr_fixed
        pcrr = pcr_fixed
    elif prm[P_ANNULUS] > 0.5:
        # annular gap pi*d*h: D_H = 2h = 2A/(pi d), so p_cr = K*pi*d^2/A^2 (K/A for D_H = sqrt(4A/pi))
        pcrl = pcrk * math.pi * dn * dn / (Avl * Avl)
        pcrr = pcrk * math.pi * dn * dn / (Avr * Avr)
    else:
        pcrl = pcrk / Avl
        pcrr = pcrk / Avr
    qvl = orifice_flow(CD, Avl, pl - pT, pcrl, rho0)
    qvr = orifice_flow(CD, Avr, pr - pT, pcrr, rho0)

    # ---- pilot nodes (6)-(13)
    As = prm[P_AS]
    V0 = prm[P_V0]
    Vd = prm[P_VDEAD]
    Vl = V0 + Vd + As * X
    Vr = V0 + Vd - As * X
    dVl = As * v
    dVr = -As * v
    E0 = prm[P_E0]
    eps = prm[P_EPS]
    gam = prm[P_GAMMA]
    p0 = prm[P_P0]
    pfloor = prm[P_PFLOOR]
    mass_law = prm[P_COMP] < 0.5
    dydt[IPL], Dl = chamber(pl, q0l - qvl, dVl, Vl, E0, eps, gam, p0, pfloor, mass_law)
    dydt[IPR], Dr = chamber(pr, q0r - qvr, dVr, Vr, E0, eps, gam, p0, pfloor, mass_law)

    # ---- main spool (1)-(5)
    b = prm[P_B]
    Al = b * prm[P_CLR]
    if join_max:
        Apos = max(b * max(X, 0.0), Al)
        Aneg = max(b * max(-X, 0.0), Al)
    else:
        Apos = b * max(X, 0.0) + Al
        Aneg = b * max(-X, 0.0) + Al
    dps = pP - pT
    Fflow = 2.0 * CD * CD * dps * prm[P_COST] * (Apos - Aneg)
    Qmain = CD * max(Apos, Aneg) * math.sqrt(dps / rho0)
    Fss = 0.0
    if prm[P_SSTOP] > 0.5:
        xms = prm[P_XMS]
        if X > xms:
            Fss = min(-prm[P_KSS] * (X - xms) - prm[P_CSS] * v, 0.0)
        elif X < -xms:
            Fss = max(prm[P_KSS] * (-xms - X) - prm[P_CSS] * v, 0.0)
    dydt[IX] = v
    dydt[IV] = ((pl - pr) * As - Fflow - prm[P_C] * v + Fss) / prm[P_M]

    # ---- ring benders and closure members (17)-(20)
    Anoz = math.pi * dn * dn / 4.0
    krb = prm[P_KRB]
    x0 = prm[P_X0]
    ks = prm[P_KSTOP]
    cs = prm[P_CSTOP]
    xmaxv = prm[P_XMAXV]
    m0 = prm[P_M0]
    crb = prm[P_CRB]

    Ffl = (pl - pT) * Anoz
    Ffr = (pr - pT) * Anoz
    dydt[IXL] = y[IWL]
    dydt[IWL] = bender(y[IXL], y[IWL], Fbl + Ffl, krb, x0, ks, cs, xminv, xmaxv, crb, m0)
    dydt[IXR] = y[IWR]
    dydt[IWR] = bender(y[IXR], y[IWR], Fbr + Ffr, krb, x0, ks, cs, xminv, xmaxv, crb, m0)

    # ---- quadratures
    dydt[IQ0L] = q0l
    dydt[IQVL] = qvl
    dydt[IQ0R] = q0r
    dydt[IQVR] = qvr

    aux[A_XREF] = Xref
    aux[A_E] = e
    aux[A_U] = u
    aux[A_UNSAT] = u_un
    aux[A_VCL] = Vcl
    aux[A_VCR] = Vcr
    aux[A_Q0L] = q0l
    aux[A_QVL] = qvl
    aux[A_Q0R] = q0r
    aux[A_QVR] = qvr
    aux[A_FFLOW] = Fflow
    aux[A_QMAIN] = Qmain
    aux[A_FBL] = Fbl
    aux[A_FBR] = Fbr
    aux[A_DVAL] = sl
    aux[A_DVAR] = sr
    aux[A_FSTOPS] = Fss
    aux[A_ML] = Vl / Dl
    aux[A_MR] = Vr / Dr
    aux[A_FFRBL] = Ffl
    aux[A_FFRBR] = Ffr
    aux[A_VOLL] = Vl
    aux[A_VOLR] = Vr
