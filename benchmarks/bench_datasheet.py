"""One datasheet of the paper's design (the default [datasheet]: 3 amplitudes x 14 frequencies plus
the refinement points, 4 steps, flow curve, 13 leakage holds, 0.7/1.3 x supply), serial against 2
loky workers, each from a cold simulation cache (a fresh output directory; numba's cache warm, as
after the first run of the tool), the 2-worker run once with the pool to start (a lone
`explorer datasheet`) and once with it running (as inside `explorer run`, which pre-starts it). Prints wall time, tasks and simulated seconds, and the ratio
in this process (the machine is shared: compare the ratio, not the seconds).

Target (issue 13): <= 30 s cold on 2 cores. Usage: python benchmarks/bench_datasheet.py
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from explorer.inputs.study import load_study
from explorer.physics.transient import StepTest, simulate
from explorer.physics.transient.paper import paper_system
from explorer.pipeline.datasheets import write_design_datasheet

ROOT = Path(__file__).resolve().parent.parent


def one(study, system, out, backend, jobs):
    t = time.perf_counter()
    ds, _ = write_design_datasheet(study, system, out, backend=backend, jobs=jobs, name="paper design")
    return time.perf_counter() - t, ds


def main():
    study = load_study(ROOT / "studies" / "paper.toml")
    system = paper_system()
    simulate(system, StepTest())  # numba warm in this process
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        ws, s = one(study, system, tmp / "serial", "serial", 1)
        wp, p = one(study, system, tmp / "loky", "loky", 2)
        ww, _ = one(study, system, tmp / "loky_warm", "loky", 2)
        wc, c = one(study, system, tmp / "loky", "loky", 2)
    print(f"tasks {s.summary['tasks']}, simulated {s.simulated_s:.2f} s of valve time")
    print(f"serial, cold cache      {ws:7.2f} s")
    print(f"2 loky workers, cold    {wp:7.2f} s   (target <= 30 s)")
    print(f"2 loky workers, pool already started (as in explorer run), cold cache {ww:7.2f} s")
    print(f"rerun from the cache    {wc:7.2f} s   ({c.summary['computed']} computed)")
    print(f"speed-up serial / 2 workers: {ws / wp:.2f}x cold pool, {ws / ww:.2f}x warm pool")
    same = {k: v for k, v in s.summary.items() if k not in ("tasks", "computed")} == {
        k: v for k, v in p.summary.items() if k not in ("tasks", "computed")
    }
    print(f"serial and 2 workers give the same datasheet: {same}")


if __name__ == "__main__":
    main()
