"""Manufacturing tolerances and the yield of a design through the simplified model of [1].

A design (A_r0, d, x0, bender) is built from parts that differ from their nominal values: a
drilled nozzle bore, a bought fixed orifice, a pre-compression set by a shim, a discharge
coefficient that scatters from orifice to orifice, a supply held by a pump compensator and a
ring bender whose stroke, blocking force and stiffness differ from the catalog's. Each
uncertain input has a distribution (:class:`Tolerance`); quasi-random seeded samples
(``scipy.stats.qmc``: scrambled Sobol' or Latin hypercube) of all of them go through the
simplified model (eqs 27–30) and the constraints (31)–(34), the same samples for every design
(common random numbers, so two designs are compared on the same parts). For each design:

* ``yield`` — the fraction of samples in which every constraint holds;
* ``stroke_margin_p05_um``, ``force_margin_p05_N`` — 5th percentiles of the margins;
* ``q_null_p95_lpm`` — 95th percentile of the null leakage per valve;
* the fraction of samples failing each constraint, and failing it alone (``only_<c>``: the
  yield the design would gain if that constraint were relaxed away);
* on request, the tolerance that hurts the yield most: the yield recomputed with that one
  tolerance removed (its input at nominal in every sample), for each tolerance in turn; the
  largest gain names it. This one-at-a-time measure costs one yield per tolerance and needs no
  extra samples; unlike Sobol' indices it does not split interactions, which is what a
  designer asks ("which tolerance would I tighten first?").

Distributions (``kind``): ``sd`` normal with an absolute standard deviation (SI),
``plus_minus`` uniform within ± an absolute half-width, ``rel_sd`` normal with a relative
standard deviation, ``rel_plus_minus`` uniform within ± a relative half-width. The bender's
catalog values take relative kinds only. Sampled values are clipped to stay physical: d, A_r0,
C_D, p_P, L_max, F_b,max, k_rb above 1 % of nominal (reached only beyond 9 standard deviations
of the defaults), x0 at zero (a gap at rest is outside the model).

Per-sample constraint checks are those of :func:`explorer.physics.constraints.evaluate_arrays`, with one
documented difference: the fail-safe check (34), when it applies, asks that the valve stays shut
with no voltage in that sample, k_rb·x0 >= f·F_flow0 with f = ``fail_safe_factor`` (default 1):
eq (34)'s 1.2 is the nominal design's allowance for hysteresis and for these very tolerances,
and checking 1.2 again in every sample would count that allowance twice. With ``q_null_max``
set (the study section defaults it to the study's ``q_null_lpm`` requirement), a sixth check,
``null_leakage``: the leakage per valve at null after motion, with the floating valve and the
hysteresis remnant force of :meth:`explorer.physics.constraints.Stage.null_state`, is at most q_null_max
in that sample (closed form, :func:`_null_check_factors`).

The bulk loop is compiled (numba) and runs in chunks of designs; the A_r0-dependent part of the
model (p_l, p_r, (q_v,r)_max, h = x_max·d) is computed once per distinct A_r0 and sample,
exactly as the sweep does per A_r0, and 1/d, d² once per distinct nozzle bore and sample.

References
----------
.. [1] P. Tamburrano et al., Energies 13(9) 2267, 2020. doi:10.3390/en13092267
.. [2] ISO 286-1:2010, Geometrical product specifications — ISO code system for tolerances on
   linear sizes, Table 1 (standard tolerance grades): over 1 up to 3 mm, IT5 = 4 µm,
   IT6 = 6 µm, IT7 = 10 µm, IT8 = 14 µm (table reproduced e.g. at
   https://engineersvault.blogspot.com/2007/02/index-of-iso-hole-and-shaft.html).
.. [3] Piezo bender data sheet, R-Photronics MTP series (http://rphotronics.com/b/product05/1536):
   "Unidirectional displacement ±20 %", "Stiffness ±20 %" (catalog tolerance of single units).
   Noliac's CMBR sheets were not found in the sources searched; ±20 % as a ±2 sd band gives the
   10 % relative spread commonly quoted for piezo actuators.
.. [4] Encyclopaedia Britannica, 11th ed., "Hydraulics" §§ 17–19: sharp-edged circular orifices,
   C_D 0.603–0.620 over heads of 1–20 ft, i.e. ±1.4 % from the head alone; with the edge
   condition of a small drilled orifice (burr, chamfer) a few per cent more.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from explorer.core.units import DISPLAY_FACTOR
from explorer.inputs.study.requirements import study_requirements
from explorer.inputs.study.tolerances import (
    BENDER_PARAMETERS,
    DEFAULT_TOLERANCES,
    KINDS,
    METHODS,
    PARAMETERS,
    Tolerance,
    Tolerances,
    parse_tolerances,
    tolerances_to_dict,
)
from explorer.physics import simplified as sm
from explorer.physics.constraints import CONSTRAINTS, Stage, evaluate_arrays

__all__ = [
    "Tolerance",
    "Tolerances",
    "Samples",
    "PARAMETERS",
    "KINDS",
    "DEFAULT_TOLERANCES",
    "TOL_CONSTRAINTS",
    "draw_samples",
    "yield_arrays",
    "yield_attribution",
    "null_leakage_samples",
    "DESIGNS_PER_CHUNK",
    "parse_tolerances",
    "tolerances_to_dict",
    "study_tolerances",
    "variate",
    "BENDER_PARAMETERS",
    "METHODS",
]

#: designs evaluated per call of the compiled loop (memory: designs × samples × 16 bytes for the
#: percentiles)
DESIGNS_PER_CHUNK = 4096

#: clip sampled positive quantities at this fraction of nominal
_FLOOR = 0.01


def study_tolerances(study, requirements=None) -> Tolerances:
    """The study's ``[tolerances]``, with ``q_null_max`` from the study's ``q_null_lpm``
    requirement (the tightest upper bound in force, defaults included, or ``requirements``)
    when the section does not set it."""
    tol = study.tolerances
    if not tol.q_null_from_requirements:
        return tol
    reqs = study_requirements(study) if requirements is None else requirements
    bounds = [
        r.max
        for r in reqs
        if getattr(r, "metric", "") == "q_null_lpm" and getattr(r, "max", None) is not None
    ]
    return dataclasses.replace(tol, q_null_max=min(bounds) / DISPLAY_FACTOR["lpm"] if bounds else None)


def variate(t: Tolerance, u):
    """The perturbation of tolerance ``t`` for uniform numbers ``u`` in (0, 1): additive (SI) for
    absolute kinds, relative (multiply nominal by 1 + result) for relative kinds."""
    from scipy.stats import norm  # scipy.stats is slow to import; only the sampler needs it

    u = np.asarray(u, dtype=float)
    z = norm.ppf(u) if t.normal else 2.0 * u - 1.0
    return t.value * z


@dataclass(frozen=True)
class Samples:
    """Per-sample perturbations (length S each), independent of the design.

    ``u`` (S, len(PARAMETERS)) keeps the uniform numbers, so a tolerance can be removed
    without redrawing the others."""

    u: np.ndarray
    d_add: np.ndarray  # [m], added to d
    x0_add: np.ndarray  # [m], added to x0
    A_mul: np.ndarray  # [-], multiplies A_r0
    Cd_mul: np.ndarray  # [-], multiplies C_D
    pP_add: np.ndarray  # [Pa], added to p_P (relative kinds converted with the nominal p_P)
    bender_mul: np.ndarray  # (3, nb, S): multipliers of L_max, F_b_max, k_rb per bender

    @property
    def n(self) -> int:
        return int(self.d_add.size)


def _uniforms(tol: Tolerances) -> np.ndarray:
    from scipy.stats import qmc  # scipy.stats is slow to import; only the sampler needs it

    dim = len(PARAMETERS)
    n = tol.n_samples
    if tol.method == "sobol":
        u = qmc.Sobol(d=dim, scramble=True, seed=tol.seed).random_base2(int(round(math.log2(n))))
    else:
        u = qmc.LatinHypercube(d=dim, seed=tol.seed).random(n)
    # open interval: a scrambled point is never exactly 0 or 1, but keep ppf finite regardless
    return np.clip(u, 1e-12, 1.0 - 1e-12)


def draw_samples(tol: Tolerances, stage: Stage, benders, u: np.ndarray | None = None) -> Samples:
    """The perturbations of every input for every sample (seeded: the same call gives the same
    numbers). ``benders``: the study's benders, in order. ``u``: reuse these uniform numbers."""
    u = _uniforms(tol) if u is None else u
    col = {p: u[:, i] for i, p in enumerate(PARAMETERS)}
    S = u.shape[0]
    zero, one = np.zeros(S), np.ones(S)

    def add(p):
        t = tol.get(p)
        return zero if t is None else variate(t, col[p])

    def mul(p, t=None):
        t = tol.get(p) if t is None else t
        return one if t is None else 1.0 + variate(t, col[p])

    pP = stage.operating_point.supply_pressure
    tp = tol.get("supply_pressure")
    if tp is None:
        pP_add = zero
    elif tp.relative:
        pP_add = pP * variate(tp, col["supply_pressure"])
    else:
        pP_add = variate(tp, col["supply_pressure"])
    # relative-kind d / x0 are relative to each design's nominal: not supported for additive inputs
    for p in ("d", "x0"):
        t = tol.get(p)
        if t is not None and t.relative:
            raise ValueError(f"tolerance of {p} must be absolute (sd or plus_minus)")
    bm = np.ones((3, len(benders), S))
    for i, p in enumerate(BENDER_PARAMETERS):
        for j, b in enumerate(benders):
            t = tol.for_bender(b.name, p)
            if t is not None:
                bm[i, j] = 1.0 + variate(t, col[p])
    ta, tc = tol.get("A_r0"), tol.get("discharge_coefficient")
    for t in (ta, tc):
        if t is not None and not t.relative:
            raise ValueError(f"tolerance of {t.parameter} must be relative (rel_sd or rel_plus_minus)")
    return Samples(
        u,
        add("d"),
        add("x0"),
        np.maximum(mul("A_r0"), _FLOOR),
        np.maximum(mul("discharge_coefficient"), _FLOOR),
        np.maximum(pP_add, (_FLOOR - 1.0) * pP),
        np.maximum(bm, _FLOOR),
    )


# ---- the model per (A_r0, sample) ----------------------------------------------------------


def _ar0_sample_quantities(stage: Stage, A_r0: np.ndarray, s: Samples):
    """h = x_max·d [m^2] (inf where no operating point) and the roughness-leakage factors per
    (distinct A_r0, sample), through eqs (27)–(30) with the sample's C_D, p_P and A_r0."""
    ms, op, oil = stage.main_stage, stage.operating_point, stage.oil
    Cd = oil.discharge_coefficient * s.Cd_mul[None, :]
    pP = op.supply_pressure + s.pP_add[None, :]
    A = A_r0[:, None] * s.A_mul[None, :]
    dF = sm.spool_load_eq27(
        Cd, ms.slot_width, ms.max_stroke, pP, op.tank_pressure, ms.flow_angle, ms.damping, ms.max_velocity
    )
    p_l = sm.p_l_eq28(A, ms.max_velocity, ms.A_s, pP, oil.density, Cd)
    p_r = sm.p_r_eq27(p_l, dF, ms.A_s)
    with np.errstate(invalid="ignore"):
        qvr = sm.qvr_max_eq30(A, p_r, ms.max_velocity, ms.A_s, pP, oil.density, Cd)
    h = sm.gap_coefficient(qvr, p_r, op.tank_pressure, oil.density, Cd)
    h = np.where(p_r > op.tank_pressure, h, np.inf)
    return np.ascontiguousarray(h, dtype=float)


def _null_check_factors(stage: Stage, A_r0: np.ndarray, s: Samples, q_max: float):
    """Per (distinct A_r0, sample): KQ = 1 − k² and XQ = A_v,q/π [m^2] of the null-leakage check.

    The leakage at null after motion, per valve, is at most ``q_max`` when the valve's rest
    opening is at most x_q, the opening that leaks q_max: with the fixed orifice (11) in series
    with the valve (14), q = C_D A_r0 A_v/√(A_r0² + A_v²)·√(2Δp/ρ0), so A_v,q = A_r0 k/√(1 − k²)
    with k = q_max/(C_D A_r0 √(2Δp/ρ0)) and x_q = A_v,q/(π d) − r (eqs 15–16, the bore limit
    left out: these openings are microns). The force balance of eqs (17)–(18) at rest
    (:func:`explorer.physics.simplified.null_float_eq11_14_18`) is monotone in x, so the rest opening
    is at most x_q exactly when, at x_q, the spring wins: k_rb (x_q + x0) >= (p(x_q) − p_T)·π d²/4
    + F_rem with (p(x_q) − p_T) = Δp·(1 − k²). k >= 1 (q_max above what the orifice can pass):
    always met (KQ = 0, XQ = inf).
    """
    op, oil = stage.operating_point, stage.oil
    Cd = oil.discharge_coefficient * s.Cd_mul[None, :]
    dp = op.supply_pressure + s.pP_add[None, :] - op.tank_pressure
    A = A_r0[:, None] * s.A_mul[None, :]
    k = q_max / (Cd * A * np.sqrt(2.0 * dp / oil.density))
    ok = k < 1.0
    kk = np.where(ok, k, 0.5)
    KQ = np.where(ok, 1.0 - kk * kk, 0.0)
    XQ = np.where(ok, A * kk / np.sqrt(1.0 - kk * kk) / np.pi, np.inf)
    return np.ascontiguousarray(KQ), np.ascontiguousarray(XQ)


#: column order of the per-constraint counts of :func:`_yield_kernel`
TOL_CONSTRAINTS = (*CONSTRAINTS, "null_leakage")
_NC = len(TOL_CONSTRAINTS)


@njit(cache=True, nogil=True)
def _select(a, k):
    """Rearrange ``a`` in place so that a[k] is its k-th smallest value, nothing larger before
    it and nothing smaller after it (Hoare's quickselect, median-of-three pivot; NaN-free
    input). Written out because numba's ``np.partition`` costs about 5 s of compilation."""
    lo = 0
    hi = a.size - 1
    while hi > lo:
        mid = (lo + hi) // 2
        if a[mid] < a[lo]:
            a[mid], a[lo] = a[lo], a[mid]
        if a[hi] < a[lo]:
            a[hi], a[lo] = a[lo], a[hi]
        if a[hi] < a[mid]:
            a[hi], a[mid] = a[mid], a[hi]
        pivot = a[mid]
        i = lo
        j = hi
        while i <= j:
            while a[i] < pivot:
                i += 1
            while pivot < a[j]:
                j -= 1
            if i <= j:
                a[i], a[j] = a[j], a[i]
                i += 1
                j -= 1
        if k <= j:
            hi = j
        elif k >= i:
            lo = i
        else:
            return


@njit(cache=True, nogil=True)
def _order_pair(buf, lo, hi, out, i):
    """The lo-th and hi-th smallest values of ``buf`` (hi = lo or lo + 1) into out[i, 0:2];
    a selection (O(S), :func:`_select`, reorders ``buf``) rather than a sort."""
    _select(buf, lo)
    out[i, 0] = buf[lo]
    if hi == lo:
        out[i, 1] = buf[lo]
    else:
        out[i, 1] = buf[lo + 1 :].min()


@njit(cache=True, nogil=True)
def _yield_kernel(
    H,
    a_idx,
    INV,
    D2,
    d_idx,
    x0,
    b_idx,
    L,
    F,
    K,
    x0_add,
    mul,
    c0,
    fs_factor,
    fail_safe,
    KQ,
    XQ,
    rem,
    r_,
    use_null,
    q_lo,
    q_hi,
    stats,
    n_pass,
    n_fail,
    n_only,
    sm_q,
    fm_q,
    sm_buf,
    fm_buf,
):
    """Every design × every sample: constraints (31)–(34) and the margins.

    H (na, S): h per distinct A_r0 and sample; INV, D2 (nd, S): 1/d and d² per distinct nozzle
    bore and sample; a_idx, d_idx, b_idx: each design's A_r0, d and bender index; x0: nominal [m]; L, F, K (nb,): catalog values; mul (3, nb, S): the bender
    multipliers; c0 (S,): π/4·(p_P − p_T) per sample. With ``use_null``, the null-leakage check
    of :func:`_null_check_factors` (KQ, XQ per A_r0 and sample; ``rem`` = |n|/V_max). Per design: ``n_pass`` samples meeting
    every constraint, ``n_fail[:, c]`` failing constraint c, ``n_only[:, c]`` failing c alone;
    with ``stats`` the q_lo / q_hi order statistics of the stroke and force margins (for the
    percentiles, linear interpolation as numpy's default) go to sm_q, fm_q (n, 2). The loop
    over samples has no branch and no division (flags as integers; x_max = h·(1/d), the meter
    test (33) as 4·h >= d²), so the compiler vectorises it.
    """
    n = x0.shape[0]
    S = x0_add.shape[0]
    fsf = fs_factor if fail_safe else 0.0
    for i in range(n):
        a = a_idx[i]
        b = b_idx[i]
        xi = x0[i]
        Hrow = H[a]
        Irow = INV[d_idx[i]]
        Drow = D2[d_idx[i]]
        mL = mul[0, b]
        mF = mul[1, b]
        mK = mul[2, b]
        Lb = L[b]
        Fb = F[b]
        Kb = K[b]
        npass = 0
        f0 = 0
        f1 = 0
        f2 = 0
        f3 = 0
        f4 = 0
        f5 = 0
        o5 = 0
        o0 = 0
        o1 = 0
        o2 = 0
        o3 = 0
        o4 = 0
        for s in range(S):
            xs = max(xi + x0_add[s], 0.0)
            h = Hrow[s]
            xm = h * Irow[s]
            Ks = Kb * mK[s]
            F0 = c0[s] * Drow[s]
            smg = Lb * mL[s] - xm - xs
            fmg = Fb * mF[s] + Ks * xs - F0
            e0 = np.int64(h == np.inf)
            e1 = np.int64(smg < 0.0) * (1 - e0)
            e2 = np.int64(fmg < 0.0)
            e3 = np.int64(4.0 * h >= Drow[s]) * (1 - e0)
            e4 = np.int64(Ks * xs < fsf * F0)
            xq = XQ[a, s] * Irow[s] - r_
            e5 = np.int64(use_null and (xq < 0.0 or F0 * KQ[a, s] + rem * Fb * mF[s] - Ks * (xq + xs) > 0.0))
            nb_ = e0 + e1 + e2 + e3 + e4 + e5
            one = np.int64(nb_ == 1)
            npass += np.int64(nb_ == 0)
            f0 += e0
            f1 += e1
            f2 += e2
            f3 += e3
            f4 += e4
            f5 += e5
            o0 += e0 * one
            o1 += e1 * one
            o2 += e2 * one
            o3 += e3 * one
            o4 += e4 * one
            o5 += e5 * one
        n_pass[i] = npass
        n_fail[i, 5] = f5
        n_only[i, 5] = o5
        n_fail[i, 0] = f0
        n_fail[i, 1] = f1
        n_fail[i, 2] = f2
        n_fail[i, 3] = f3
        n_fail[i, 4] = f4
        n_only[i, 0] = o0
        n_only[i, 1] = o1
        n_only[i, 2] = o2
        n_only[i, 3] = o3
        n_only[i, 4] = o4
        if stats:
            for s in range(S):
                xs = max(xi + x0_add[s], 0.0)
                h = Hrow[s]
                sm_buf[s] = Lb * mL[s] - h * Irow[s] - xs if h < np.inf else -np.inf
                fm_buf[s] = Fb * mF[s] + Kb * mK[s] * xs - c0[s] * Drow[s]
            _order_pair(sm_buf, q_lo, q_hi, sm_q, i)
            _order_pair(fm_buf, q_lo, q_hi, fm_q, i)


def _percentile_index(q: float, S: int) -> tuple[int, int, float]:
    k = q * (S - 1)
    lo = int(math.floor(k))
    return lo, min(lo + 1, S - 1), k - lo


def yield_arrays(
    stage: Stage,
    benders,
    A_r0,
    d,
    bender_index,
    x0,
    tol: Tolerances,
    *,
    fail_safe: bool,
    samples: Samples | None = None,
    stats: bool = True,
    q_low: float = 0.05,
    designs_per_chunk: int = DESIGNS_PER_CHUNK,
) -> dict:
    """Yield and margin percentiles of each design (1-d arrays, SI) under ``tol``.

    Parameters
    ----------
    stage : Stage
    benders : sequence of :class:`explorer.physics.params.Bender` (the index space of ``bender_index``)
    A_r0, d, x0 : nominal fixed-orifice area [m^2], nozzle bore [m], pre-compression [m]
    bender_index : int array, index into ``benders``
    tol : Tolerances
    fail_safe : whether eq (34) is a constraint (the study's choice, as in the sweep)
    samples : reuse these (default: drawn from ``tol``)
    stats : also the ``q_low`` percentiles of the stroke and force margins (a sort per design)

    Returns
    -------
    dict of arrays, one value per design: ``yield``, ``n_samples``, ``fail_<c>`` and ``only_<c>``
    (fractions of samples) for each constraint c, and with ``stats`` ``stroke_margin_p05`` [m]
    and ``force_margin_p05`` [N].
    """
    A_r0 = np.atleast_1d(np.asarray(A_r0, dtype=float))
    n = A_r0.size
    d = np.ascontiguousarray(np.broadcast_to(np.asarray(d, dtype=float), (n,)))
    x0 = np.ascontiguousarray(np.broadcast_to(np.asarray(x0, dtype=float), (n,)))
    bidx = np.ascontiguousarray(np.broadcast_to(np.asarray(bender_index, dtype=np.int64), (n,)))
    s = draw_samples(tol, stage, benders) if samples is None else samples
    S = s.n
    uniq, a_idx = np.unique(A_r0, return_inverse=True)
    H = _ar0_sample_quantities(stage, uniq, s)
    ud, d_idx = np.unique(d, return_inverse=True)
    dd = np.maximum(ud[:, None] + s.d_add[None, :], _FLOOR * ud[:, None])
    INV = np.ascontiguousarray(1.0 / dd)
    D2 = np.ascontiguousarray(dd * dd)
    d_idx = d_idx.astype(np.int64)
    op = stage.operating_point
    c0 = np.ascontiguousarray(0.25 * np.pi * (op.supply_pressure + s.pP_add - op.tank_pressure))
    L = np.array([b.L_max for b in benders], dtype=float)
    F = np.array([b.F_b_max for b in benders], dtype=float)
    K = np.array([b.k_rb for b in benders], dtype=float)
    mul = np.ascontiguousarray(s.bender_mul)
    lo, hi, frac = _percentile_index(q_low, S)
    n_pass = np.zeros(n, dtype=np.int64)
    n_fail = np.zeros((n, _NC), dtype=np.int64)
    n_only = np.zeros((n, _NC), dtype=np.int64)
    sm_q = np.full((n, 2), np.nan)
    fm_q = np.full((n, 2), np.nan)
    sm_buf = np.empty(S)
    fm_buf = np.empty(S)
    a_idx = a_idx.astype(np.int64)
    use_null = tol.q_null_max is not None
    KQ, XQ = _null_check_factors(stage, uniq, s, tol.q_null_max if use_null else 1.0)
    rem = abs(float(stage.remnant_voltage)) / float(stage.drive_voltage)
    step = max(1, int(designs_per_chunk))
    for i0 in range(0, n, step):
        sl = slice(i0, min(n, i0 + step))
        _yield_kernel(
            H,
            a_idx[sl],
            INV,
            D2,
            d_idx[sl],
            x0[sl],
            bidx[sl],
            L,
            F,
            K,
            s.x0_add,
            mul,
            c0,
            float(tol.fail_safe_factor),
            bool(fail_safe),
            KQ,
            XQ,
            rem,
            float(stage.roughness),
            use_null,
            lo,
            hi,
            bool(stats),
            n_pass[sl],
            n_fail[sl],
            n_only[sl],
            sm_q[sl],
            fm_q[sl],
            sm_buf,
            fm_buf,
        )
    out = {"yield": n_pass / S, "n_samples": np.full(n, S)}
    for j, c in enumerate(TOL_CONSTRAINTS):
        out[f"fail_{c}"] = n_fail[:, j] / S
        out[f"only_{c}"] = n_only[:, j] / S
    if stats:
        with np.errstate(invalid="ignore"):  # -inf (no operating point) at both order statistics
            for key, qq in (("stroke_margin_p05", sm_q), ("force_margin_p05", fm_q)):
                out[key] = np.where(qq[:, 1] == qq[:, 0], qq[:, 0], qq[:, 0] + frac * (qq[:, 1] - qq[:, 0]))
    return out


def yield_attribution(
    stage: Stage,
    benders,
    A_r0,
    d,
    bender_index,
    x0,
    tol: Tolerances,
    *,
    fail_safe: bool,
    samples: Samples | None = None,
) -> dict:
    """For each varying input, the yield with that one tolerance removed (same samples).

    Returns ``{"yield": base, "without": {parameter: array}, "worst": array of names}``: the
    worst tolerance of a design is the one whose removal raises its yield most ("" when no
    removal raises it).
    """
    s = draw_samples(tol, stage, benders) if samples is None else samples
    base = yield_arrays(
        stage, benders, A_r0, d, bender_index, x0, tol, fail_safe=fail_safe, samples=s, stats=False
    )["yield"]
    without = {}
    for p in tol.active:
        t2 = tol.without(p)
        s2 = draw_samples(t2, stage, benders, u=s.u)
        without[p] = yield_arrays(
            stage, benders, A_r0, d, bender_index, x0, t2, fail_safe=fail_safe, samples=s2, stats=False
        )["yield"]
    names = list(without)
    if names:
        gain = np.stack([without[p] - base for p in names])
        best = np.argmax(gain, axis=0)
        worst = np.where(gain.max(axis=0) > 0, np.array(names, dtype=object)[best], "")
    else:
        worst = np.full(np.size(base), "", dtype=object)
    return {"yield": base, "without": without, "worst": worst}


def null_leakage_samples(
    stage: Stage,
    benders,
    A_r0,
    d,
    bender_index,
    x0,
    tol: Tolerances,
    samples: Samples | None = None,
    q: float = 0.95,
) -> np.ndarray:
    """The ``q`` percentile of the null leakage per valve [m^3/s] of each design over the samples,
    through :func:`explorer.physics.constraints.evaluate_arrays` (its ``q_null``, whatever model of the null
    it implements), one call per sample over all the designs."""
    s = draw_samples(tol, stage, benders) if samples is None else samples
    A_r0 = np.atleast_1d(np.asarray(A_r0, dtype=float))
    n = A_r0.size
    d = np.broadcast_to(np.asarray(d, dtype=float), (n,))
    x0 = np.broadcast_to(np.asarray(x0, dtype=float), (n,))
    bidx = np.broadcast_to(np.asarray(bender_index, dtype=np.int64), (n,))
    L = np.array([b.L_max for b in benders], dtype=float)[bidx]
    F = np.array([b.F_b_max for b in benders], dtype=float)[bidx]
    K = np.array([b.k_rb for b in benders], dtype=float)[bidx]
    qn = np.empty((s.n, n))
    for j in range(s.n):
        st = _sample_stage(stage, s, j)
        o = evaluate_arrays(
            st,
            A_r0 * s.A_mul[j],
            np.maximum(d + s.d_add[j], 0.01 * d),
            L * s.bender_mul[0, bidx, j],
            F * s.bender_mul[1, bidx, j],
            K * s.bender_mul[2, bidx, j],
            np.maximum(x0 + s.x0_add[j], 0.0),
        )
        qn[j] = o["q_null"]
    return np.percentile(qn, q * 100.0, axis=0)


def _sample_stage(stage: Stage, s: Samples, j: int) -> Stage:
    """The stage of sample ``j`` (its C_D and p_P)."""
    oil = dataclasses.replace(
        stage.oil, discharge_coefficient=stage.oil.discharge_coefficient * float(s.Cd_mul[j])
    )
    op = dataclasses.replace(
        stage.operating_point, supply_pressure=stage.operating_point.supply_pressure + float(s.pP_add[j])
    )
    return dataclasses.replace(stage, oil=oil, operating_point=op)


# ---- the study section ----------------------------------------------------------------------
