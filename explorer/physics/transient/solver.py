"""Adaptive stiff integrator for the transient model, compiled with numba.

:func:`rodas4` is the 6-stage, order 4(3), L-stable and stiffly accurate Rosenbrock
method RODAS of Hairer & Wanner [1] (coefficients of rodas.f, METH = 1), with

* a finite-difference Jacobian (and df/dt) once per step, reused for rejected steps;
* a dense LU with partial pivoting written for small systems, whose substitutions skip the
  zero entries of the factors (the same sums, bit for bit while they are finite: :func:`_lu_solve`);
* the predictive step-size controller of Gustafsson (as in [1] and rodas.f);
* its 3rd-order dense output, used to sample the solution on a fixed output grid;
* restarts at demand discontinuities (``breaks``), so no step straddles one.

The whole loop runs in compiled code and calls :func:`explorer.physics.transient.model.rhs`
directly, so one call integrates a whole test. numba's on-disk cache of :func:`rodas4` is
keyed on this file only: it does not see a change of ``model.py``, so a change there must
come with a change of this file (or a cleared cache), else the cached integrator keeps the
old right-hand side (last done for the bore limit's squaring form of its power). :func:`solve_scipy` integrates the same
compiled right-hand side with :func:`scipy.integrate.solve_ivp` for cross-checks.

References
----------
.. [1] E. Hairer, G. Wanner, "Solving Ordinary Differential Equations II. Stiff and
   Differential-Algebraic Problems", 2nd ed., Springer 1996, Sect. IV.7 (RODAS).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from explorer.physics.transient.model import DEM_STEPS, NAUX, rhs

__all__ = ["rodas4", "solve_scipy", "STATUS_MESSAGES"]

STATUS_MESSAGES = {
    0: "The solver successfully reached the end of the integration interval.",
    1: "Step size became too small (below 1e-14 s): the model is too stiff or discontinuous here.",
    2: "Too many steps (solver.max_steps reached).",
    3: "The right-hand side returned a non-finite value at the start of a segment.",
}

# RODAS (METH = 1) coefficients, Hairer & Wanner rodas.f
_GAMMA = 0.25
_C2, _C3, _C4 = 0.386, 0.21, 0.63
_D1, _D2, _D3, _D4 = 0.25, -0.1043, 0.1035, -0.3620000000000023e-01
_A21 = 1.544
_A31, _A32 = 0.9466785280815826, 0.2557011698983284
_A41, _A42, _A43 = 3.314825187068521, 2.896124015972201, 0.9986419139977817
_A51, _A52, _A53, _A54 = 1.221224509226641, 6.019134481288629, 12.53708332932087, -0.6878860361058950
_C21 = -5.6688
_C31, _C32 = -2.430093356833875, -0.2063599157091915
_C41, _C42, _C43 = -0.1073529058151375, -9.594562251023355, -20.47028614809616
_C51, _C52, _C53, _C54 = 7.496443313967647, -10.24680431464352, -33.99990352819905, 11.70890893206160
_C61, _C62, _C63, _C64, _C65 = (
    8.083246795921522,
    -7.981132988064893,
    -31.52159432874371,
    16.31930543123136,
    -6.058818238834054,
)
_E21, _E22, _E23, _E24, _E25 = (
    10.12623508344586,
    -7.487995877610167,
    -34.80091861555747,
    -7.992771707568823,
    1.025137723295662,
)
_E31, _E32, _E33, _E34, _E35 = (
    -0.6762803392801253,
    6.087714651680015,
    16.43084320892478,
    24.76722511418386,
    -6.594389125716872,
)


@njit(cache=True)
def _lu_factor(a, piv):
    """In-place LU with partial pivoting of the square matrix ``a``; False if singular."""
    n = a.shape[0]
    for k in range(n):
        p = k
        amax = abs(a[k, k])
        for i in range(k + 1, n):
            if abs(a[i, k]) > amax:
                amax = abs(a[i, k])
                p = i
        piv[k] = p
        if amax == 0.0:
            return False
        if p != k:
            for j in range(n):
                tmp = a[k, j]
                a[k, j] = a[p, j]
                a[p, j] = tmp
        inv = 1.0 / a[k, k]
        for i in range(k + 1, n):
            if a[i, k] != 0.0:
                f = a[i, k] * inv
                a[i, k] = f
                for j in range(k + 1, n):
                    a[i, j] -= f * a[k, j]
    return True


@njit(cache=True)
def _lu_nonzeros(a, nzptr, nzidx, nzval):
    """The nonzero entries of the factors of :func:`_lu_factor`, row by row, for
    :func:`_lu_solve`: row i's strictly lower ones (ascending column) at
    ``nzptr[2i]:nzptr[2i+1]``, its strictly upper ones at ``nzptr[2i+1]:nzptr[2i+2]``, their
    columns in ``nzidx`` and values in ``nzval``."""
    n = a.shape[0]
    q = 0
    for i in range(n):
        nzptr[2 * i] = q
        for j in range(i):
            if a[i, j] != 0.0:
                nzidx[q] = j
                nzval[q] = a[i, j]
                q += 1
        nzptr[2 * i + 1] = q
        for j in range(i + 1, n):
            if a[i, j] != 0.0:
                nzidx[q] = j
                nzval[q] = a[i, j]
                q += 1
    nzptr[2 * n] = q


@njit(cache=True)
def _quadrature_nonzeros(J, nd, qptr, qidx, qval):
    """The nonzero entries J[i, j], j < nd, of the quadrature rows i >= nd (ascending j) at
    ``qptr[i-nd]:qptr[i-nd+1]``, their columns in ``qidx`` and values in ``qval``."""
    n = J.shape[0]
    q = 0
    for i in range(nd, n):
        qptr[i - nd] = q
        for j in range(nd):
            if J[i, j] != 0.0:
                qidx[q] = j
                qval[q] = J[i, j]
                q += 1
    qptr[n - nd] = q


@njit(cache=True)
def _lu_solve(a, piv, b, nzptr, nzidx, nzval):
    """Solve in place ``a x = b`` with the factors of :func:`_lu_factor`, whose off-diagonal
    nonzeros :func:`_lu_nonzeros` listed.

    The dense substitution's sums, term by term in the same order, without the terms whose
    factor entry is 0: those subtract a zero, which leaves every sum as it was (but for the sign
    of a sum that is exactly 0), so the solution is the dense one bit for bit while every term
    is finite (the 16 x 16 matrix of the model keeps 85 or so of its 240 off-diagonal entries
    after fill-in, in its runs; 6-7 % less integration time, ``benchmarks/bench_solves.py``).
    Where a term overflows (an overflowed stage, a tiny pivot) the inf or NaN spreads along the
    nonzero entries only, where the dense sums' 0 * inf made a NaN of rows it does not reach."""
    n = a.shape[0]
    for k in range(n):
        p = piv[k]
        if p != k:
            tmp = b[k]
            b[k] = b[p]
            b[p] = tmp
    for i in range(1, n):
        s = b[i]
        for q in range(nzptr[2 * i], nzptr[2 * i + 1]):
            s -= nzval[q] * b[nzidx[q]]
        b[i] = s
    for i in range(n - 1, -1, -1):
        s = b[i]
        for q in range(nzptr[2 * i + 1], nzptr[2 * i + 2]):
            s -= nzval[q] * b[nzidx[q]]
        b[i] = s / a[i, i]


@njit(cache=True)
def _stage_solve(a, piv, b, nd, gh, nzptr, nzidx, nzval, qptr, qidx, qval):
    """Solve (I/(gamma h) - J) k = b in place, J block lower triangular: LU on the leading
    nd x nd block, then k_i = gamma h (b_i + sum_j J_ij k_j) for the quadrature rows i >= nd.
    ``nzptr, nzidx, nzval``: of :func:`_lu_nonzeros`; ``qptr, qidx, qval``: of
    :func:`_quadrature_nonzeros` (arrays, not tuples: tuples measured 1.4 % slower)."""
    _lu_solve(a, piv, b, nzptr, nzidx, nzval)
    for i in range(nd, b.size):
        s = b[i]
        for q in range(qptr[i - nd], qptr[i - nd + 1]):
            s += qval[q] * b[qidx[q]]
        b[i] = gh * s


@njit(cache=True, nogil=True)  # no GIL held: a worker's parent watch runs during a long call
def rodas4(
    y0,
    t0,
    t_end,
    breaks,
    t_out,
    prm,
    dem,
    rtol,
    atol,
    yscale,
    nd,
    col_ptr,
    row_idx,
    grp_ptr,
    grp_cols,
    h_max,
    h0,
    max_steps,
):
    """Integrate the model from ``t0`` to ``t_end`` with RODAS (see module docstring).

    Parameters
    ----------
    y0 : initial state [SI], length NY.
    t0, t_end : interval [s].
    breaks : sorted times [s] of discontinuities of the demand; each starts a new segment.
    t_out : sorted output times [s] within [t0, t_end].
    prm, dem : packed parameters and demand (see :mod:`explorer.physics.transient.model`).
    rtol : relative tolerance [-]. atol : absolute tolerance per state [SI].
    yscale : nominal magnitude of each state [SI] (finite-difference increments).
    nd : the first ``nd`` states feed back; the others are quadratures whose Jacobian
        columns are zero, so the linear systems are solved on the leading nd x nd block and
        the quadrature rows follow by substitution.
    col_ptr, row_idx, grp_ptr, grp_cols : sparsity and column groups of the Jacobian
        (:func:`explorer.physics.transient.model.column_groups`): one right-hand-side evaluation per
        group of structurally independent columns.
    h_max, h0 : largest and first step [s]. max_steps : step budget.

    Returns
    -------
    Y : (len(t_out), NY) states at ``t_out``; rows after a failure are NaN.
    stats : [status, n_accepted, n_rejected, n_rhs, n_jacobian, t_reached].
    """
    n = y0.size
    nout = t_out.size
    Y = np.empty((nout, n))  # rows from the first not reached: NaN, at the end
    stats = np.zeros(6)
    aux = np.empty(NAUX)
    y = y0.copy()
    ynew = np.empty(n)
    ytmp = np.empty(n)
    f0 = np.empty(n)
    f1 = np.empty(n)
    fx = np.empty(n)
    J = np.zeros((n, n))
    A = np.empty((nd, nd))
    piv = np.empty(nd, dtype=np.int64)
    nzptr = np.empty(2 * nd + 1, dtype=np.int64)
    nzidx = np.empty(nd * nd, dtype=np.int64)
    nzval = np.empty(nd * nd)
    nq = max((n - nd) * nd, 1)
    qptr = np.empty(n - nd + 1, dtype=np.int64)
    qidx = np.empty(nq, dtype=np.int64)
    qval = np.empty(nq)
    dys = np.empty(n)
    ng = grp_ptr.size - 1
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    k5 = np.empty(n)
    k6 = np.empty(n)
    sqeps = math.sqrt(2.220446049250313e-16)
    n_acc = 0
    n_rej = 0
    n_fev = 0
    n_jev = 0
    status = 0

    iout = 0
    while iout < nout and t_out[iout] <= t0:
        for i in range(n):
            Y[iout, i] = y0[i]
        iout += 1

    # segment boundaries
    nb = 0
    for tb in breaks:
        if t0 < tb < t_end:
            nb += 1
    bounds = np.empty(nb + 1)
    j = 0
    for tb in breaks:
        if t0 < tb < t_end:
            bounds[j] = tb
            j += 1
    bounds[nb] = t_end

    t = t0
    for seg in range(nb + 1):
        tb = bounds[seg]
        if tb <= t:
            continue
        rhs(t, y, prm, dem, f0, aux)
        n_fev += 1
        finite = True
        for i in range(n):
            if not math.isfinite(f0[i]):
                finite = False
        if not finite:
            status = 3
            break
        h = min(h0, h_max, tb - t)
        first = True
        reject = False
        hold = h
        errold = 1.0
        while t < tb:
            if n_acc + n_rej >= max_steps:
                status = 2
                break
            last = False
            if t + h >= tb - 1e-12 * max(abs(tb), 1e-6):
                h = tb - t
                last = True
            # Jacobian and df/dt by forward differences (unchanged across rejections)
            if not reject:
                for g in range(ng):
                    for q in range(grp_ptr[g], grp_ptr[g + 1]):
                        jc = grp_cols[q]
                        yj = y[jc]
                        ytmp[jc] = yj
                        y[jc] = yj + sqeps * max(abs(yj), yscale[jc])
                        dys[jc] = y[jc] - yj
                    rhs(t, y, prm, dem, f1, aux)
                    for q in range(grp_ptr[g], grp_ptr[g + 1]):
                        jc = grp_cols[q]
                        y[jc] = ytmp[jc]
                        for r in range(col_ptr[jc], col_ptr[jc + 1]):
                            i = row_idx[r]
                            J[i, jc] = (f1[i] - f0[i]) / dys[jc]
                dt = sqeps * max(abs(t), 1e-3)
                if int(dem[0]) == DEM_STEPS:  # piecewise-constant demand: autonomous in a segment
                    for i in range(n):
                        fx[i] = 0.0
                elif t + dt < tb:
                    rhs(t + dt, y, prm, dem, f1, aux)
                    for i in range(n):
                        fx[i] = (f1[i] - f0[i]) / dt
                else:
                    rhs(t - dt, y, prm, dem, f1, aux)
                    for i in range(n):
                        fx[i] = (f0[i] - f1[i]) / dt
                n_fev += ng + (0 if int(dem[0]) == DEM_STEPS else 1)
                n_jev += 1
                _quadrature_nonzeros(J, nd, qptr, qidx, qval)
            # one Rosenbrock step
            ok = True
            fac_g = 1.0 / (_GAMMA * h)
            gh = _GAMMA * h
            for i in range(nd):
                for jc in range(nd):
                    A[i, jc] = -J[i, jc]
                A[i, i] += fac_g
            if not _lu_factor(A, piv):
                ok = False
            else:
                _lu_nonzeros(A, nzptr, nzidx, nzval)
            err = 1e10
            if ok:
                for i in range(n):
                    k1[i] = f0[i] + h * _D1 * fx[i]
                _stage_solve(A, piv, k1, nd, gh, nzptr, nzidx, nzval, qptr, qidx, qval)
                for i in range(n):
                    ytmp[i] = y[i] + _A21 * k1[i]
                rhs(t + _C2 * h, ytmp, prm, dem, f1, aux)
                for i in range(n):
                    k2[i] = f1[i] + h * _D2 * fx[i] + _C21 * k1[i] / h
                _stage_solve(A, piv, k2, nd, gh, nzptr, nzidx, nzval, qptr, qidx, qval)
                for i in range(n):
                    ytmp[i] = y[i] + _A31 * k1[i] + _A32 * k2[i]
                rhs(t + _C3 * h, ytmp, prm, dem, f1, aux)
                for i in range(n):
                    k3[i] = f1[i] + h * _D3 * fx[i] + (_C31 * k1[i] + _C32 * k2[i]) / h
                _stage_solve(A, piv, k3, nd, gh, nzptr, nzidx, nzval, qptr, qidx, qval)
                for i in range(n):
                    ytmp[i] = y[i] + _A41 * k1[i] + _A42 * k2[i] + _A43 * k3[i]
                rhs(t + _C4 * h, ytmp, prm, dem, f1, aux)
                for i in range(n):
                    k4[i] = f1[i] + h * _D4 * fx[i] + (_C41 * k1[i] + _C42 * k2[i] + _C43 * k3[i]) / h
                _stage_solve(A, piv, k4, nd, gh, nzptr, nzidx, nzval, qptr, qidx, qval)
                for i in range(n):
                    ytmp[i] = y[i] + _A51 * k1[i] + _A52 * k2[i] + _A53 * k3[i] + _A54 * k4[i]
                rhs(t + h, ytmp, prm, dem, f1, aux)
                for i in range(n):
                    k5[i] = f1[i] + (_C51 * k1[i] + _C52 * k2[i] + _C53 * k3[i] + _C54 * k4[i]) / h
                _stage_solve(A, piv, k5, nd, gh, nzptr, nzidx, nzval, qptr, qidx, qval)
                for i in range(n):
                    ytmp[i] += k5[i]
                rhs(t + h, ytmp, prm, dem, f1, aux)
                for i in range(n):
                    k6[i] = (
                        f1[i] + (_C61 * k1[i] + _C62 * k2[i] + _C63 * k3[i] + _C64 * k4[i] + _C65 * k5[i]) / h
                    )
                _stage_solve(A, piv, k6, nd, gh, nzptr, nzidx, nzval, qptr, qidx, qval)
                n_fev += 5
                s = 0.0
                for i in range(n):
                    ynew[i] = ytmp[i] + k6[i]
                    sk = atol[i] + rtol * max(abs(y[i]), abs(ynew[i]))
                    r = k6[i] / sk
                    s += r * r
                err = math.sqrt(s / n)
                if not math.isfinite(err):
                    err = 1e10
            # step-size control (Gustafsson predictive controller, as in rodas.f)
            fac = max(1.0 / 6.0, min(5.0, err**0.25 / 0.9))
            hnew = h / fac
            if err <= 1.0:
                if not first:
                    facpred = (hold / h) * (err * err / errold) ** 0.25 / 0.9
                    facpred = max(1.0 / 6.0, min(5.0, facpred))
                    fac = max(fac, facpred)
                    hnew = h / fac
                first = False
                hold = h
                errold = max(0.01, err)
                if reject:
                    hnew = min(hnew, h)
                reject = False
                # dense output on (t, t + h]
                tn = bounds[seg] if last else t + h
                while iout < nout and t_out[iout] <= tn:
                    th = (t_out[iout] - t) / h
                    th1 = 1.0 - th
                    for i in range(n):
                        c3 = _E21 * k1[i] + _E22 * k2[i] + _E23 * k3[i] + _E24 * k4[i] + _E25 * k5[i]
                        c4 = _E31 * k1[i] + _E32 * k2[i] + _E33 * k3[i] + _E34 * k4[i] + _E35 * k5[i]
                        Y[iout, i] = y[i] * th1 + th * (ynew[i] + th1 * (c3 + th * c4))
                    iout += 1
                for i in range(n):
                    y[i] = ynew[i]
                t = tn
                n_acc += 1
                rhs(t, y, prm, dem, f0, aux)
                n_fev += 1
                h = min(hnew, h_max)
            else:
                reject = True
                n_rej += 1
                h = hnew
                if h < 1e-14:
                    status = 1
                    break
        if status != 0:
            break
    for k in range(iout, nout):
        for i in range(n):
            Y[k, i] = np.nan
    stats[0] = status
    stats[1] = n_acc
    stats[2] = n_rej
    stats[3] = n_fev
    stats[4] = n_jev
    stats[5] = t
    return Y, stats


def solve_scipy(method, y0, t0, t_end, breaks, t_out, prm, dem, rtol, atol, h_max, fun=None):
    """Integrate the same model with :func:`scipy.integrate.solve_ivp` segment by segment.

    ``fun(t, y, prm, dem, dydt, aux)`` defaults to the compiled :func:`rhs`; pass
    ``rhs.py_func`` for a plain-Python/numpy right-hand side. Returns ``(Y, stats, message)``
    with the layout of :func:`rodas4` (status 0 on success, 1 on failure).
    """
    from scipy.integrate import solve_ivp  # deferred: scipy.integrate only for these cross-checks, not rodas4

    fun = rhs if fun is None else fun
    aux = np.empty(NAUX)

    def f(t, y):
        out = np.empty_like(y)
        fun(t, y, prm, dem, out, aux)
        return out

    bounds = [t0] + [b for b in breaks if t0 < b < t_end] + [t_end]
    Y = np.full((t_out.size, y0.size), np.nan)
    y = np.asarray(y0, dtype=float).copy()
    nfev = njev = 0
    nsteps = -1  # solve_ivp does not report its step count when t_eval is given
    message = "The solver successfully reached the end of the integration interval."
    status = 0
    first = t_out <= t0
    Y[first] = y0
    t_reached = t0
    for a, b in zip(bounds[:-1], bounds[1:]):
        sel = (t_out > a) & (t_out <= b)
        t_eval = np.unique(np.r_[t_out[sel], b])
        sol = solve_ivp(f, (a, b), y, method=method, rtol=rtol, atol=atol, max_step=h_max, t_eval=t_eval)
        nfev += sol.nfev
        njev += sol.njev
        if not sol.success:
            status = 1
            message = sol.message
            break
        Y[sel] = sol.y.T[: int(sel.sum())]
        y = sol.y[:, -1].copy()
        t_reached = b
    stats = np.array([status, nsteps, 0, nfev, njev, t_reached], dtype=float)
    return Y, stats, message
