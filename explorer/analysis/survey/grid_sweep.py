"""Grid sweep of the design space A_r0 × d × x0 × bender through the simplified model.

The model separates: p_l, p_r, (q_v,r)_max and h = x_max·d depend on A_r0 alone; F_flow0 on d
alone; the x0 rules on (d, bender). The sweep computes those once per axis value, then a fused
compiled loop over the grid computes x_max = h/d and the violation bits of (31)–(34) per point,
in chunks of A_r0 so that memory stays bounded whatever the grid size. Only the feasible points
(index, stroke margin and x0, 24 bytes each) are kept for the ranking; their other columns are
computed afterwards, for the rows the ranking keeps.

A free x0 (``[design_space] x0 = "free"``, the default) is a design variable: each (A_r0, d,
bender) gets an axis of ``x0_points`` values x0_k = x0_lo + t_k·(L_max − x_max − x0_lo),
t_k = k/(n − 1), from the lower bound x0_lo (eq (34)'s fail-safe value when the fail-safe
constraint is on, else eq (32)'s minimum: :func:`explorer.physics.constraints.x0_lower_bound`)
to the stroke limit (31). Every point of the axis is checked against (31)–(34) and counted; the
sweep keeps one point per (A_r0, d, bender), the x0 that serves the yield and the objective
(the rule is :func:`explorer.physics.constraints.x0_free`, which this kernel computes for a grid):

    maximise   min(s, c, ρ)     ties: the smallest x0 (the most stroke margin, the ranking's objective)
    s = (L_max − x_max − x0)/L_max            relative stroke margin (31)
    c = 1 − F_seat/(k_rb·x0)                  relative seat margin at null after motion
    F_seat = F_flow0 + K_dv·|n|               :func:`explorer.physics.constraints.x0_seat_force`

over the feasible points of the axis, ρ = :data:`explorer.physics.constraints.X0_SEAT_MARGIN`.
s is how far the bender's stroke may fall short of the catalog (relative) before (31) fails,
c how far its stiffness may (relative) before the valve floats off its seat at null after motion
(the null-leakage loss of the yield, which more pre-compression cures); the two move against each
other with x0, so their smaller one is the nearer failure and the rule centres x0 between them,
but stops raising x0 once the seat has the margin ρ (3 sd of the catalog's spread), keeping the
rest of the stroke as margin. Where no point has both margins positive (the valve floats
off its seat at every x0 short of the stroke limit), the objective decides: the lower bound, the
most stroke margin. The x0 kept is the first point where c >= min(s, ρ), or the one before it
(whichever scores higher): both conditions are monotone along the axis, so the kernel
finds it by counting, with no division in the loop over x0, and every quantity of (A_r0, d) and
of (d, bender) is computed outside that loop.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from explorer.core.errors import StudyError
from explorer.core.jit import lazy_njit
from explorer.inputs.study import Study
from explorer.physics.constraints import (
    CONSTRAINTS,
    X0_SEAT_MARGIN,
    x0_of_rule,
    x0_seat_force,
)

__all__ = ["Grid", "SweepResult", "build_grid", "sweep", "POINTS_PER_CHUNK"]

#: grid points handled per chunk
POINTS_PER_CHUNK = 1_000_000

#: memory per feasible point, sweep and ranking together (measured: 188 bytes at 1.3e6 feasible
#: points of the paper's stage, peak RSS over the baseline, /tmp study of 1.45e7 points)
BYTES_PER_FEASIBLE = 200


def memory_budget() -> int:
    """Bytes the sweep may keep: half the physical memory available now (8 GiB if unknown)."""
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")) // 2
    except (ValueError, OSError, AttributeError):
        return 8 << 30


def _estimate_feasible(g: Grid, points: int) -> float:
    """Feasible points of the whole grid, from every k-th A_r0 row (about ``points`` points)."""
    na, nd, nx, nb = g.shape
    per_a = nd * nx * nb
    m = max(1, min(na, points // max(per_a, 1)))
    rows = np.unique(np.linspace(0, na - 1, m).round().astype(np.int64))
    cap = rows.size * per_a
    buf = np.empty(cap, dtype=np.int64), np.empty(cap), np.empty(cap)
    n = _run_kernel(g, rows, 0, np.zeros(len(CONSTRAINTS), dtype=np.int64), *buf)
    return n * na / rows.size


def _too_big(study, g: Grid, feasible: float, budget: int) -> StudyError:
    need = feasible * BYTES_PER_FEASIBLE
    return StudyError(
        f"{study.source} [design_space]: {g.size:.3g} grid points, about {feasible:.3g} of them "
        f"feasible: ranking them needs about {need / 2**30:.3g} GiB, more than the "
        f"{budget / 2**30:.3g} GiB this machine can give (half its free memory); use fewer "
        f"points (A_r0 or d n, benders), e.g. at most about {g.size * budget / need:.3g}"
    )


@dataclass(frozen=True)
class Grid:
    """The axis arrays of a sweep, with the per-axis quantities of the model (SI)."""

    A_r0: np.ndarray  # (na,)
    d: np.ndarray  # (nd,)
    x0: np.ndarray  # (nx, nd, nb): x0 per (x0 index, d, bender); free x0: (1, nd, nb) its lower bound
    bender_names: tuple
    L_max: np.ndarray  # (nb,)
    F_b_max: np.ndarray  # (nb,)
    k_rb: np.ndarray  # (nb,)
    p_l: np.ndarray  # (na,)
    p_r: np.ndarray
    qvr_max: np.ndarray
    h: np.ndarray  # (na,) x_max*d, inf where no operating point
    operating: np.ndarray  # (na,) bool
    F_flow0: np.ndarray  # (nd,)
    x0_failsafe: np.ndarray  # (nd, nb)
    fail_safe: bool
    #: free x0: the axis fractions t_k (nx,) from the lower bound (0) to the stroke limit (1);
    #: empty for a pinned x0 (a rule or given values: ``x0``)
    x0_t: np.ndarray = field(default_factory=lambda: np.empty(0))
    F_seat: np.ndarray = field(
        default_factory=lambda: np.empty((0, 0))
    )  # (nd, nb) [N], free x0: x0_seat_force
    seat_margin: float = X0_SEAT_MARGIN

    @property
    def free(self) -> bool:
        return self.x0_t.size > 0

    @property
    def shape(self) -> tuple:
        nx = self.x0_t.size if self.free else self.x0.shape[0]
        return (len(self.A_r0), len(self.d), nx, len(self.bender_names))

    @property
    def size(self) -> int:
        return int(np.prod(self.shape))


def build_grid(study: Study, *, A_r0=None, d=None) -> Grid:
    """Axis arrays and per-axis quantities of ``study``'s design space (optionally other axes)."""
    stage = study.stage()
    ds = study.design_space
    A = np.asarray(ds.A_r0.values() if A_r0 is None else A_r0, dtype=float)
    D = np.asarray(ds.d.values() if d is None else d, dtype=float)
    benders = list(study.benders)
    L = np.array([b.L_max for b in benders])
    F = np.array([b.F_b_max for b in benders])
    K = np.array([b.k_rb for b in benders])
    x0_fs = stage.x0_failsafe(D[:, None], K[None, :])
    free = {}
    if ds.x0_rule is not None:
        X0 = x0_of_rule(stage, ds.x0_rule, D[:, None], F[None, :], K[None, :], fail_safe=study.fail_safe)
        X0 = np.broadcast_to(X0, (len(D), len(benders)))[None, :, :]
        if ds.x0_free:
            free = {
                "x0_t": np.linspace(0.0, 1.0, ds.x0_points),
                "F_seat": np.ascontiguousarray(
                    np.broadcast_to(x0_seat_force(stage, D[:, None], F[None, :]), (len(D), len(benders)))
                ),
            }
    else:
        vals = ds.x0.values()
        X0 = np.broadcast_to(vals[:, None, None], (len(vals), len(D), len(benders)))
    p_l, p_r, qvr, h, operating = stage.ar0_quantities(A)
    return Grid(
        A,
        D,
        np.ascontiguousarray(X0, dtype=float),
        tuple(b.name for b in benders),
        L,
        F,
        K,
        p_l,
        p_r,
        qvr,
        h,
        operating,
        stage.F_flow0(D),
        np.ascontiguousarray(x0_fs),
        study.fail_safe,
        **free,
    )


@lazy_njit(cache=True, nogil=True)
def _grid_kernel(h, operating, d, X0, L, F, K, F0, X0fs, fail_safe, a_offset, counts, idx, smv):
    """The fused loop over a block of A_r0 rows: constraints (31)-(34) at every point.

    ``counts[i]`` accumulates the points violating constraint i (``CONSTRAINTS`` order); the
    feasible points' flat grid indices and stroke margins go to ``idx``/``smv`` in grid order.
    Returns the number of feasible points.
    """
    na = h.shape[0]
    nd = d.shape[0]
    nx, _, nb = X0.shape
    per_a = nd * nx * nb
    n = 0
    for a in range(na):
        ha = h[a]
        op = operating[a]
        base = (a + a_offset) * per_a
        for j in range(nd):
            dj = d[j]
            xm = ha / dj
            f0 = F0[j]
            meter = 4.0 * xm >= dj
            for k in range(nx):
                for b in range(nb):
                    x0 = X0[k, j, b]
                    ok = True
                    if not op:
                        counts[0] += 1
                        ok = False
                    else:
                        if xm + x0 > L[b]:
                            counts[1] += 1
                            ok = False
                        if meter:
                            counts[3] += 1
                            ok = False
                    if f0 > F[b] + K[b] * x0:
                        counts[2] += 1
                        ok = False
                    if fail_safe and x0 < X0fs[j, b]:
                        counts[4] += 1
                        ok = False
                    if ok:
                        idx[n] = base + (j * nx + k) * nb + b
                        smv[n] = L[b] - xm - x0
                        n += 1
    return n


@lazy_njit(cache=True, nogil=True)
def _free_kernel(
    h, operating, d, T, X0lo, Fseat, L, F, K, F0, X0fs, fail_safe, rho, a_offset, counts, idx, smv, xv
):
    """The fused loop over a block of A_r0 rows with a free x0 (see the module docstring): every
    point of each (A_r0, d, bender)'s x0 axis x0_k = x0_lo + T[k]·max(L − x_max − x0_lo, 0)
    checked against (31)-(34) and counted in ``counts``; per (A_r0, d, bender) with a feasible
    point, the x0 of the free rule: its flat grid index, stroke margin and x0 go to ``idx``,
    ``smv``, ``xv``. Returns the number kept."""
    na = h.shape[0]
    nd = d.shape[0]
    nx = T.shape[0]
    nb = L.shape[0]
    per_a = nd * nx * nb
    inv_L = 1.0 / L
    n = 0
    c0 = 0
    c1 = 0
    c2 = 0
    c3 = 0
    c4 = 0
    for a in range(na):
        ha = h[a]
        op = operating[a]
        base = (a + a_offset) * per_a
        for j in range(nd):
            dj = d[j]
            f0 = F0[j]
            if not op:  # x_max undefined: every point lacks an operating point; x0 = x0_lo on the axis
                c0 += nx * nb
                for b in range(nb):
                    lo = X0lo[j, b]
                    if f0 > F[b] + K[b] * lo:
                        c2 += nx
                    if fail_safe and lo < X0fs[j, b]:
                        c4 += nx
                continue
            xm = ha / dj
            if 4.0 * xm >= dj:
                c3 += nx * nb
                meter = True
            else:
                meter = False
            for b in range(nb):
                # per (A_r0, d, bender), outside the loop over x0: the offsets u = x0 - x0_lo at
                # which (31), (32) and (34) turn, and the seat's force
                lo = X0lo[j, b]
                Kb = K[b]
                smax = L[b] - xm - lo  # (31) holds for u <= smax
                span = max(smax, 0.0)
                ufv = (f0 - F[b]) / Kb - lo  # (32) fails for u < ufv
                ufs = X0fs[j, b] - lo if fail_safe else -np.inf  # (34) fails for u < ufs
                ulow = max(ufv, ufs)
                iL = inv_L[b]
                fseat = Fseat[j, b]
                ns = 0
                nfv = 0
                nfs = 0
                nlow = 0
                nunreached = 0
                if smax < 0.0:  # x0_lo already exceeds the stroke limit: every point of the axis is x0_lo
                    ns = nx
                    nfv = nx * np.int64(ufv > 0.0)
                    nfs = nx * np.int64(ufs > 0.0)
                elif ufv <= 0.0 and ufs <= 0.0:
                    # the axis starts at the lower bound, which meets (32) and (34) (and u <= smax
                    # meets (31)): only the seat condition varies along it
                    for k in range(nx):  # no branch, no division: the compiler vectorises it
                        u = T[k] * span
                        m = min((smax - u) * iL, rho)
                        nunreached += Kb * (lo + u) * (1.0 - m) < fseat
                else:  # a lower bound rounded below (32) or (34): check every point
                    for k in range(nx):
                        u = T[k] * span
                        ns += u > smax
                        nfv += u < ufv
                        nfs += u < ufs
                        nlow += u < ulow
                        m = min((smax - u) * iL, rho)
                        nunreached += Kb * (lo + u) * (1.0 - m) < fseat
                c1 += ns
                c2 += nfv
                c4 += nfs
                k_hi = nx - 1 - ns
                if meter or nlow > k_hi:
                    continue
                ks = max(nlow, nunreached)
                if span == 0.0:  # one x0 on the whole axis: its first feasible point
                    ks = nlow
                elif ks > k_hi:  # the seat margin never catches up: the largest feasible x0
                    ks = k_hi
                elif ks > nlow:  # the point before may score higher (the crossing lies between)
                    ua = T[ks - 1] * span
                    ub = T[ks] * span
                    sa = min((smax - ua) * iL, 1.0 - fseat / max(Kb * (lo + ua), 1e-300), rho)
                    sb = min((smax - ub) * iL, 1.0 - fseat / max(Kb * (lo + ub), 1e-300), rho)
                    if sa >= sb:
                        ks -= 1
                u = T[ks] * span
                if min((smax - u) * iL, 1.0 - fseat / max(Kb * (lo + u), 1e-300)) <= 0.0:
                    ks = nlow  # no x0 has both margins: the objective decides, the most stroke margin
                Lb = L[b]
                x0 = lo + T[ks] * span
                idx[n] = base + (j * nx + ks) * nb + b
                smv[n] = Lb - xm - x0
                xv[n] = x0
                n += 1
    counts[0] += c0
    counts[1] += c1
    counts[2] += c2
    counts[3] += c3
    counts[4] += c4
    return n


@lazy_njit(cache=True, nogil=True)
def _x0_of_index(idx, X0, nd, nx, nb, out):
    """x0 of each flat grid index of a pinned-x0 grid (X0 (nx, nd, nb))."""
    for i in range(idx.shape[0]):
        r = idx[i] % (nd * nx * nb)
        j = r // (nx * nb)
        k = (r // nb) % nx
        b = r % nb
        out[i] = X0[k, j, b]


def _run_kernel(g: Grid, rows, a_offset, counts, idx, smv, xv) -> int:
    """The grid kernel on the A_r0 rows ``rows`` (a slice or an index array) of ``g``."""
    h = np.ascontiguousarray(g.h[rows])
    op = np.ascontiguousarray(g.operating[rows])
    if g.free:
        return _free_kernel(
            h,
            op,
            g.d,
            g.x0_t,
            np.ascontiguousarray(g.x0[0]),
            g.F_seat,
            g.L_max,
            g.F_b_max,
            g.k_rb,
            g.F_flow0,
            g.x0_failsafe,
            g.fail_safe,
            float(g.seat_margin),
            a_offset,
            counts,
            idx,
            smv,
            xv,
        )
    n = _grid_kernel(
        h,
        op,
        g.d,
        g.x0,
        g.L_max,
        g.F_b_max,
        g.k_rb,
        g.F_flow0,
        g.x0_failsafe,
        g.fail_safe,
        a_offset,
        counts,
        idx,
        smv,
    )
    _, nd, nx, nb = g.shape
    _x0_of_index(idx[:n], g.x0, nd, nx, nb, xv[:n])
    return n


@dataclass
class SweepResult:
    """Feasible points of a sweep and the count of each violation over the whole grid."""

    grid: Grid
    #: flat indices into grid.shape: every feasible point ascending; free x0: the point kept per
    #: feasible (A_r0, d, bender), in the order of (A_r0, d, bender)
    feasible_index: np.ndarray
    stroke_margin: np.ndarray  # [m], per feasible point
    violation_counts: dict  # constraint -> number of grid points violating it
    n_points: int
    x0: np.ndarray = field(default_factory=lambda: np.empty(0))  # [m], per feasible point

    @property
    def n_feasible(self) -> int:
        return int(self.feasible_index.size)

    def unravel(self, flat):
        """(a, j, k, b) index arrays of flat grid indices."""
        return np.unravel_index(np.asarray(flat, dtype=np.int64), self.grid.shape)


def sweep(study: Study, *, points_per_chunk: int = POINTS_PER_CHUNK, grid: Grid | None = None) -> SweepResult:
    """Evaluate every point of the study's grid; keep the feasible ones.

    Memory: two buffers of ``points_per_chunk`` (16 bytes a point) plus 16 bytes per feasible
    point, whatever the grid size; the ranking then needs about :data:`BYTES_PER_FEASIBLE` per
    feasible point in all. A grid whose feasible points would not fit in :func:`memory_budget`
    is refused up front (StudyError with the memory it would need), from the feasible fraction of
    a sample of its A_r0 rows, and the sweep stops with the same error should it get there.
    """
    g = build_grid(study) if grid is None else grid
    na, nd, nx, nb = g.shape
    per_a = nd * nx * nb
    budget = memory_budget()
    if g.size * BYTES_PER_FEASIBLE > budget:  # the worst case might not fit: estimate, refuse up front
        est = _estimate_feasible(g, points_per_chunk)
        if est * BYTES_PER_FEASIBLE > budget:
            raise _too_big(study, g, est, budget)
    step = max(1, points_per_chunk // max(per_a, 1))
    cap = min(step, na) * per_a
    idx_buf = np.empty(cap, dtype=np.int64)
    sm_buf = np.empty(cap, dtype=np.float64)
    x0_buf = np.empty(cap, dtype=np.float64)
    counts = np.zeros(len(CONSTRAINTS), dtype=np.int64)
    idx_parts, sm_parts, x0_parts = [], [], []
    kept = 0
    for a0 in range(0, na, step):
        a1 = min(na, a0 + step)
        n = _run_kernel(g, slice(a0, a1), a0, counts, idx_buf, sm_buf, x0_buf)
        if n:
            idx_parts.append(idx_buf[:n].copy())
            sm_parts.append(sm_buf[:n].copy())
            x0_parts.append(x0_buf[:n].copy())
            kept += n
            if kept * BYTES_PER_FEASIBLE > budget:  # the estimate was low: stop before memory runs out
                raise _too_big(study, g, kept * na / a1, budget)
    idx = np.concatenate(idx_parts) if idx_parts else np.empty(0, dtype=np.int64)
    smv = np.concatenate(sm_parts) if sm_parts else np.empty(0)
    x0 = np.concatenate(x0_parts) if x0_parts else np.empty(0)
    return SweepResult(g, idx, smv, dict(zip(CONSTRAINTS, counts.tolist())), g.size, x0)
