"""The cost of tuning one design and of the unknowns' band of one design, serial
against 2 worker processes, with the number of full-model simulations each needs; and the
paper study end to end (each confirmed design tuned, bands included), cold, with --jobs 2.

Tuning: explorer.analysis.control.tuning.tune_system on the paper's design (the study's step tests and default
requirements; the scan's batch in a 2-process pool for the parallel case, the simplex stays
serial). Band: explorer.analysis.control.bands.sensitivity_system on the same design (16 Sobol points + the
nominal, the study's 6 tests). Each is checked to give the same numbers serial and parallel.
Noisy on a shared machine: read the simulations/s and the ratios, not the seconds alone.
Structures: the same design tuned with the controller structure in the search (the study's
[tuning] structures, default six) against gains only (structures = ["pid"]), serial, in the
same process: simulations and seconds per design, and what each finds (score, structure, the
worst repeat's hold ripple and settling). --structures-only runs that part alone.
Usage: python benchmarks/bench_tuning.py [--no-pipeline] [--structures-only]
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import explorer  # noqa: E402
from explorer.analysis.control.bands import sensitivity_system  # noqa: E402
from explorer.analysis.control.tuning import TuningSpec, step_tests, tune_system  # noqa: E402
from explorer.api import design_system  # noqa: E402
from explorer.inputs.study.requirements import study_requirements  # noqa: E402
from explorer.inputs.study.tests import resolve_tests  # noqa: E402
from explorer.physics.transient import StepTest, simulate  # noqa: E402
from explorer.physics.transient.paper import paper_system  # noqa: E402
from explorer.pipeline.tasks import bench_tests  # noqa: E402

STUDY = ROOT / "studies" / "paper.toml"
DESIGN = {"A_r0": "0.1 mm^2", "d": "1 mm", "bender": "CMBR08"}


def _warm(_):
    simulate(paper_system(), StepTest(step=1e-4, hold_time=1e-4, zero_time=1e-4))
    return os.getpid()


def _worst(res, key):
    vals = [m.get(key, float("nan")) for m in res.metrics.values()]
    return "NaN" if any(v != v for v in vals) else f"{max(vals):.3g}"


def structures_against_gains(study, system, steps, reqs):
    """Tune ``system`` with gains only and with the structures in the search; print both."""
    kw = study.tuning.spec_kwargs()
    out = {}
    for what, structures in (("gains only", ("pid",)), ("structures + gains", kw["structures"])):
        spec = TuningSpec(**{**kw, "structures": tuple(structures)})
        t = time.perf_counter()
        res = tune_system(system, steps, reqs, spec)
        out[what] = (res, time.perf_counter() - t)
    base_s = out["gains only"][1]
    for what, (res, wall) in out.items():
        print(
            f"tuning the paper design, {what} ({len(steps)} steps): {res.n_simulations} simulations, "
            f"{wall:.1f} s per design ({wall / base_s:.2f} x gains only); picked {res.structure}/"
            f"{res.anti_windup}, feasible {res.feasible} (every repeat), score {res.score:.4g}, worst "
            f"repeat hold ripple {_worst(res, 'hold_ripple_um_worst')} um, settling "
            f"{_worst(res, 'settling_time_ms_worst')} ms, q_null {_worst(res, 'q_null_lpm_worst')} L/min; "
            f"missed: {'; '.join(res.missed) or 'none'}"
        )


def main():
    study = explorer.load_study(STUDY)
    _, _, system = design_system(study, DESIGN)
    tests = resolve_tests(study)
    reqs = study_requirements(study, tests)
    steps = step_tests(bench_tests(tests))
    spec = TuningSpec(**study.tuning.spec_kwargs())
    _warm(0)
    structures_against_gains(study, system, steps, reqs)
    if "--structures-only" in sys.argv:
        return
    t = time.perf_counter()
    serial = tune_system(system, steps, reqs, spec)
    t_serial = time.perf_counter() - t
    with ProcessPoolExecutor(2) as pool:
        list(pool.map(_warm, range(2)))
        t = time.perf_counter()
        par = tune_system(system, steps, reqs, spec, map_fn=pool.map)
        t_par = time.perf_counter() - t
        assert par.gains == serial.gains, "serial and parallel tuning differ"
        t = time.perf_counter()
        b_serial = sensitivity_system(system, bench_tests(tests))
        tb_serial = time.perf_counter() - t
        t = time.perf_counter()
        b_par = sensitivity_system(system, bench_tests(tests), map_fn=pool.map)
        tb_par = time.perf_counter() - t
    assert b_par.to_frame().equals(b_serial.to_frame()), "serial and parallel bands differ"
    print(
        f"tuning one design (paper's, {len(steps)} step tests x {tests.step_repeats} repeats): "
        f"{serial.n_simulations} simulations; serial {t_serial:.2f} s ({serial.n_simulations / t_serial:.0f}/s), "
        f"2 workers {t_par:.2f} s (x{t_serial / t_par:.2f}); feasible {serial.feasible}, "
        f"worst rise {serial.worst_rise_time_ms:.2f} ms (fixed gains {serial.start_worst_rise_time_ms:.2f} ms)"
    )
    print(
        f"band of one design ({len(b_serial.sample)} Sobol points + nominal, {len(bench_tests(tests))} tests): "
        f"{b_serial.n_simulations} simulations; serial {tb_serial:.2f} s, 2 workers {tb_par:.2f} s "
        f"(x{tb_serial / tb_par:.2f})"
    )
    if "--no-pipeline" in sys.argv:
        return
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "NUMBA_CACHE_DIR": str(Path(tmp) / "numba")}
        # the paper's study with each confirmed design tuned (paper.toml pins the paper's gains)
        auto = Path(tmp) / "paper_auto.toml"
        auto.write_text(STUDY.read_text().replace('[tuning]\nmode = "fixed"', '[tuning]\nmode = "auto"'))
        cmd = [
            sys.executable,
            "-m",
            "explorer.cli",
            "run",
            str(auto),
            "--out",
            str(Path(tmp) / "out"),
            "--jobs",
            "2",
        ]
        t = time.perf_counter()
        r = subprocess.run(cmd, env=env, capture_output=True, text=True)
        wall = time.perf_counter() - t
        m = re.search(r"^timings: (.*)$", r.stdout, re.M)
        print(
            f"paper study end to end, cold numba and simulation caches, --jobs 2, tuning and bands: {wall:.1f} s "
            f"(exit {r.returncode}; target <= 60 s)  {m.group(1) if m else ''}"
        )


if __name__ == "__main__":
    main()
