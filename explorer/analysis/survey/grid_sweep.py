"""Grid sweep of the design space A_r0 × d × x0 × bender through the simplified model.

The model separates: p_l, p_r, (q_v,r)_max and h = x_max·d depend on A_r0 alone; F_flow0 on d
alone; the x0 rules on (d, bender). The sweep computes those once per axis value, then a fused
compiled loop over the grid computes x_max = h/d and the violation bits of (31)–(34) per point,
in chunks of A_r0 so that memory stays bounded whatever the grid size. Only the feasible points
(index and stroke margin, 16 bytes each) are kept for the ranking; their other columns are
computed afterwards, for the rows the ranking keeps.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from explorer.core.errors import StudyError
from explorer.core.jit import lazy_njit
from explorer.inputs.study import Study
from explorer.physics.constraints import CONSTRAINTS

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
    n = _grid_kernel(
        np.ascontiguousarray(g.h[rows]),
        np.ascontiguousarray(g.operating[rows]),
        g.d,
        g.x0,
        g.L_max,
        g.F_b_max,
        g.k_rb,
        g.F_flow0,
        g.x0_failsafe,
        g.fail_safe,
        0,
        np.zeros(len(CONSTRAINTS), dtype=np.int64),
        np.empty(cap, dtype=np.int64),
        np.empty(cap),
    )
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
    x0: np.ndarray  # (nx, nd, nb): x0 per (x0 index, d, bender)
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

    @property
    def shape(self) -> tuple:
        return (len(self.A_r0), len(self.d), self.x0.shape[0], len(self.bender_names))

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
    if ds.x0_rule == "fail-safe":
        X0 = x0_fs[None, :, :]
    elif ds.x0_rule == "minimum":
        X0 = stage.x0_minimum(D[:, None], F[None, :], K[None, :])[None, :, :]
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


@dataclass
class SweepResult:
    """Feasible points of a sweep and the count of each violation over the whole grid."""

    grid: Grid
    feasible_index: np.ndarray  # flat indices into grid.shape, ascending
    stroke_margin: np.ndarray  # [m], per feasible point
    violation_counts: dict  # constraint -> number of grid points violating it
    n_points: int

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
    counts = np.zeros(len(CONSTRAINTS), dtype=np.int64)
    idx_parts, sm_parts = [], []
    kept = 0
    for a0 in range(0, na, step):
        a1 = min(na, a0 + step)
        n = _grid_kernel(
            g.h[a0:a1],
            g.operating[a0:a1],
            g.d,
            g.x0,
            g.L_max,
            g.F_b_max,
            g.k_rb,
            g.F_flow0,
            g.x0_failsafe,
            g.fail_safe,
            a0,
            counts,
            idx_buf,
            sm_buf,
        )
        if n:
            idx_parts.append(idx_buf[:n].copy())
            sm_parts.append(sm_buf[:n].copy())
            kept += n
            if kept * BYTES_PER_FEASIBLE > budget:  # the estimate was low: stop before memory runs out
                raise _too_big(study, g, kept * na / a1, budget)
    idx = np.concatenate(idx_parts) if idx_parts else np.empty(0, dtype=np.int64)
    smv = np.concatenate(sm_parts) if sm_parts else np.empty(0)
    return SweepResult(g, idx, smv, dict(zip(CONSTRAINTS, counts.tolist())), g.size)
