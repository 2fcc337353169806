"""Design points per second of the sweep (simplified model + constraints + feasibility).

Three implementations of the same model, in one run, on one core:

* a plain per-point Python loop (``math``), on a subsample;
* plain numpy broadcasting of every quantity per point (``explorer.physics.constraints.evaluate_arrays``),
  on a subsample of 10^6 points;
* the package's sweep (per-axis quantities once, fused compiled loop over the grid, chunked),
  on >= 10^7 points, with what the ranking needs (feasible indices and stroke margins).

Ratios are printed against the Python loop measured in the same process (machines here are
shared and noisy: compare ratios, not absolute numbers). Usage: python benchmarks/bench_sweep.py
"""

from __future__ import annotations

import dataclasses
import math
import time
import tracemalloc

import numpy as np

import explorer
from explorer.analysis.survey.grid_sweep import build_grid, sweep
from explorer.inputs.study import Range
from explorer.physics.constraints import evaluate_arrays


def python_loop(stage, A, D, benders, fail_safe=True):
    ms, op, oil = stage.main_stage, stage.operating_point, stage.oil
    pP, pT, rho, CD = op.supply_pressure, op.tank_pressure, oil.density, oil.discharge_coefficient
    As, v = ms.A_s, ms.max_velocity
    dF = CD**2 * ms.slot_width * ms.max_stroke * (pP - pT) * math.cos(ms.flow_angle) + ms.damping * v
    n_feasible = 0
    for a in A:
        pl = pP - 0.5 * rho * (v * As / (CD * a)) ** 2
        pr = pl - dF / As
        q = v * As + CD * a * math.sqrt(2 * (pP - pr) / rho)
        for d in D:
            F0 = math.pi * d * d / 4 * (pP - pT)
            for b in benders:
                x0 = 1.2 * F0 / b.k_rb
                if pr <= pT:
                    continue
                xm = q / (CD * math.pi * d * math.sqrt(2 * (pr - pT) / rho))
                ok = (xm + x0 <= b.L_max) and (F0 <= b.F_b_max + b.k_rb * x0) and (4 * xm < d)
                ok = ok and (not fail_safe or x0 >= 1.2 * F0 / b.k_rb)
                n_feasible += ok
    return n_feasible


def rate(n, seconds):
    return n / seconds


def main():
    study = explorer.load_study("studies/paper.toml")
    ds = dataclasses.replace(
        study.design_space,
        A_r0=Range(0.05e-6, 0.4e-6, 1000),
        d=Range(0.4e-3, 1.6e-3, 1700),
        x0="fail-safe",  # one x0 per point, as the loops below (the free x0 axis: bench_search.py)
    )
    big = study.replace(design_space=ds)
    stage = big.stage()
    benders = list(big.benders)

    # baseline: Python loop on 40 x 85 x 6 points
    A_s, D_s = ds.A_r0.values()[::25], ds.d.values()[::20]
    t = time.perf_counter()
    python_loop(stage, A_s, D_s, benders)
    t_loop = time.perf_counter() - t
    r_loop = rate(len(A_s) * len(D_s) * len(benders), t_loop)

    # plain numpy broadcast of every quantity per point, on 100 x 1700 x 6 = 1.02e6 points
    g = build_grid(big)
    A3 = g.A_r0[:100, None, None]
    D3 = g.d[None, :, None]
    t = time.perf_counter()
    o = evaluate_arrays(stage, A3, D3, g.L_max, g.F_b_max, g.k_rb, g.x0[0][None], fail_safe=True)
    np.flatnonzero(o["feasible"])
    t_np = time.perf_counter() - t
    r_np = rate(o["feasible"].size, t_np)

    # the package's sweep on the whole grid (compile first, outside the timing)
    sweep(big, grid=build_grid(big))
    tracemalloc.start()
    t = time.perf_counter()
    res = sweep(big, grid=g)
    t_sw = time.perf_counter() - t
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    r_sw = rate(res.n_points, t_sw)

    print(
        f"grid: {res.n_points:.3g} points ({len(g.A_r0)} A_r0 x {len(g.d)} d x {len(benders)} benders), "
        f"{res.n_feasible} feasible"
    )
    print(f"{'implementation':<44}{'points/s':>12}{'x loop':>10}")
    for name, r in [
        ("python loop (subsample)", r_loop),
        ("numpy broadcast, every quantity (1e6 pts)", r_np),
        ("sweep: fused compiled loop, feasible points kept", r_sw),
    ]:
        print(f"{name:<44}{r:>12.3g}{r / r_loop:>10.1f}")
    print(
        f"sweep peak traced memory: {peak / 2**20:.1f} MiB for {res.n_points:.3g} points "
        f"({res.n_feasible * 16 / 2**20:.1f} MiB of it the feasible index + margin)"
    )
    print(
        f"target >= 2e8 points/s on one core: sweep {'meets' if r_sw >= 2e8 else 'misses'} it "
        f"({r_sw / 2e8:.2f} of target)"
    )


if __name__ == "__main__":
    main()
