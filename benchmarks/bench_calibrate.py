"""Calibration benchmark (issue 14): the shipped example (studies/calibration/paper_rig.toml), a
four-parameter fit (filter N, Bouc-Wen alpha*d_v, amplifier xi and omega_n) to six tests with one
held out, serial against 2 workers, with the number of full-model tests each needs.

Baseline, in the same process: the mean wall time of one simulation of each of the six tests,
so the ratios say how much of the fit is simulation (1.0 = nothing but simulations, serially)
and what two workers buy. Target of the issue: <= 60 s on 2 cores.

    python benchmarks/bench_calibrate.py [--quick]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from explorer.analysis.calibration.fitting import calibrate, design_system
from explorer.inputs.calibration_file import load_calibration
from explorer.inputs.study import load_study
from explorer.physics.transient import simulate

ROOT = Path(__file__).resolve().parent.parent


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="one start, no profiles (a smoke run)")
    args = ap.parse_args()
    study = load_study(ROOT / "studies" / "paper.toml")
    spec = load_calibration(ROOT / "studies" / "calibration" / "paper_rig.toml", study)
    system = design_system(study, spec.design)
    for t in spec.data.tests.values():  # compile and warm up
        simulate(system, t)
    t0 = time.perf_counter()
    reps = 3
    for _ in range(reps):
        for t in spec.data.tests.values():
            simulate(system, t)
    per_sim = (time.perf_counter() - t0) / (reps * len(spec.data.tests))
    print(f"baseline: one full-model test {per_sim * 1e3:.1f} ms (mean of the {len(spec.data.tests)} tests)")
    kw = {"starts": 1, "profile": "none"} if args.quick else {}
    rows = []
    for jobs in (1, 2):
        t0 = time.perf_counter()
        res = calibrate(study, spec, jobs=jobs, **kw)
        wall = time.perf_counter() - t0
        rows.append((jobs, wall, res.n_simulations))
        print(
            f"jobs={jobs}: {wall:.1f} s, {res.n_simulations} full-model tests, "
            f"{wall / (res.n_simulations * per_sim):.2f} x the serial simulation time"
        )
    (_, w1, _), (_, w2, _) = rows
    print(f"2 workers: {w1 / w2:.2f} x faster than 1 (target: <= 60 s on 2 cores; measured {w2:.1f} s)")
    for s in res.statements():
        print(f"  {s}")


if __name__ == "__main__":
    main()
