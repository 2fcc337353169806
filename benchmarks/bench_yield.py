"""Design × sample evaluations per second of the yield (issue 12), against the plain sweep's
design points per second measured in the same run, on one core.

* the sweep (explorer.analysis.survey.grid_sweep.sweep) on a 1000 × 1700 × 6 grid of the paper's study: points/s;
* the yield only (constraints (31)–(34) per sample, counts per constraint), on up to 10^5
  feasible designs of that grid × 1024 Sobol' samples: design-samples/s (target >= 1e8);
* the yield with the 5th-percentile margins (one partition per design), same designs;
* every feasible design of the paper study (studies/paper.toml) with 1000 samples each
  (1024, Sobol' rounds up) with the percentiles: seconds (target <= 10 s);
* the whole robust selection of the paper study (yield of every feasible design, ranking,
  5 distinct candidates, their null-leakage percentile and one-at-a-time attribution).

Machines here are shared and noisy: compare the ratio to the sweep, not absolute numbers.
Usage: python benchmarks/bench_yield.py
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

import explorer
from explorer.analysis.robust.selection import robust_selection
from explorer.analysis.robust.tolerances import Tolerances, draw_samples, yield_arrays
from explorer.analysis.survey.grid_sweep import sweep
from explorer.api import run_study
from explorer.inputs.study import Range


def best_of(fn, repeat=3):
    best = float("inf")
    out = None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def main():
    study = explorer.load_study("studies/paper.toml")
    ds = dataclasses.replace(
        study.design_space, A_r0=Range(0.05e-6, 0.4e-6, 1000), d=Range(0.4e-3, 1.6e-3, 1700)
    )
    big = study.replace(design_space=ds)
    sweep(study)  # compile / load the cache
    t_sw, sw = best_of(lambda: sweep(big))
    sweep_rate = sw.n_points / t_sw
    print(f"sweep: {sw.n_points:.3g} points in {t_sw:.3f} s = {sweep_rate:.3g} points/s")

    stage, benders = study.stage(), list(study.benders)
    g = sw.grid
    a, j, k, b = sw.unravel(sw.feasible_index)
    take = np.linspace(0, a.size - 1, min(a.size, 100_000)).astype(np.int64)
    A, D, B = g.A_r0[a[take]], g.d[j[take]], b[take]
    X0 = sw.x0[take]  # each feasible point's x0 (a free x0: the one the sweep chose)
    tol = Tolerances()
    s = draw_samples(tol, stage, benders)
    n = A.size * s.n
    yield_arrays(stage, benders, A[:10], D[:10], B[:10], X0[:10], tol, fail_safe=study.fail_safe, samples=s)
    t_y, _ = best_of(
        lambda: yield_arrays(
            stage, benders, A, D, B, X0, tol, fail_safe=study.fail_safe, samples=s, stats=False
        )
    )
    print(
        f"yield only: {A.size} designs x {s.n} samples in {t_y:.3f} s = {n / t_y:.3g} design-samples/s "
        f"({n / t_y / sweep_rate:.2f} x the sweep's points/s; target 1e8: "
        f"{'met' if n / t_y >= 1e8 else 'NOT met'})"
    )
    t_s, _ = best_of(
        lambda: yield_arrays(stage, benders, A, D, B, X0, tol, fail_safe=study.fail_safe, samples=s), repeat=1
    )
    print(f"yield + 5th percentiles: {n / t_s:.3g} design-samples/s ({n / t_s / sweep_rate:.2f} x the sweep)")

    sr = run_study(study)
    r = sr.ranked
    idx = {x.name: i for i, x in enumerate(benders)}
    tol1000 = dataclasses.replace(tol, samples=1000)
    args = (
        r["A_r0_mm2"].to_numpy() * 1e-6,
        r["d_mm"].to_numpy() * 1e-3,
        r["bender"].map(idx).to_numpy(),
        r["x0_mm"].to_numpy() * 1e-3,
    )
    t_p, _ = best_of(lambda: yield_arrays(stage, benders, *args, tol1000, fail_safe=study.fail_safe))
    print(
        f"paper study: yield and percentiles of all {len(r)} feasible designs x {tol1000.n_samples} samples "
        f"in {t_p:.3f} s (target <= 10 s: {'met' if t_p <= 10 else 'NOT met'})"
    )
    t_r, res = best_of(
        lambda: robust_selection(stage, benders, r, tol, fail_safe=study.fail_safe, k=5), repeat=1
    )
    print(
        f"paper study: robust selection (yield, ranking, 5 distinct candidates, null-leakage percentile, "
        f"attribution) in {t_r:.3f} s; {res.ranking.summary()}"
    )


if __name__ == "__main__":
    main()
