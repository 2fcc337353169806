"""Calibration benchmark: the README's walkthrough (studies/calibration/paper_rig.toml, a
four-parameter fit of filter N, Bouc-Wen alpha*d_v, amplifier xi and omega_n to six tests with
one held out) on 2 workers, as ``explorer calibrate`` runs it, with the full-model tests each
stage of the fit needs.

Baseline, in the same process: the mean wall time of one simulation of each of the six tests.
The ratio ``wall / (simulations x baseline / 2)`` says how much of the walkthrough is simulation
on two workers (1.0 = nothing else, perfectly parallel), so it holds on a machine shared with
other jobs; the wall time itself is the target's (<= 60 s on 2 cores, unshared).
Before the smarter profiles and starts, the walkthrough needed 2192 simulations (126 s on an
unshared machine); ``--serial`` also runs it on one worker.

    python benchmarks/bench_calibrate.py [--quick] [--serial]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from explorer.analysis.calibration.fitting import calibrate, measured_system
from explorer.inputs.calibration_file import load_calibration
from explorer.inputs.study import load_study
from explorer.physics.transient import simulate

ROOT = Path(__file__).resolve().parent.parent
#: simulations the walkthrough needed before (multistart of 2, every profile point refitted)
BEFORE_SIMULATIONS = 2192


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="one start, no profiles (a smoke run)")
    ap.add_argument("--serial", action="store_true", help="also run on one worker")
    args = ap.parse_args()
    study = load_study(ROOT / "studies" / "paper.toml")
    spec = load_calibration(ROOT / "studies" / "calibration" / "paper_rig.toml", study)
    system = measured_system(study, spec.design)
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
    for jobs in (1, 2) if args.serial else (2,):
        t0 = time.perf_counter()
        res = calibrate(study, spec, jobs=jobs, **kw)
        wall = time.perf_counter() - t0
        ideal = res.n_simulations * per_sim / jobs
        print(
            f"jobs={jobs}: {wall:.1f} s, {res.n_simulations} full-model tests "
            f"({BEFORE_SIMULATIONS} before: {BEFORE_SIMULATIONS / res.n_simulations:.2f} x fewer), "
            f"{wall / ideal:.2f} x the ideal {ideal:.1f} s of {jobs} worker(s) at the baseline"
        )
        print("  by stage: " + ", ".join(f"{k} {v}" for k, v in res.simulations_by_stage.items()))
    print(f"target: <= 60 s on 2 unshared cores; measured {wall:.1f} s (machine shared: see the ratio)")
    for s in res.summary_lines():
        print(f"  {s}")


if __name__ == "__main__":
    main()
