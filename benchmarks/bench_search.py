"""The search's figures: the paper study's closed loop end to end, and the sweep with a free x0
(an x0 axis per (A_r0, d, bender)).

* ``explorer run studies/paper.toml`` from a fresh output directory, cold (nothing of the study
  computed; numba's compiled code cached), ``--jobs 2``: the loop's wall time (from the
  console's first ``search:`` line to its last ``search round`` line, stamped here as they
  arrive) and the whole run's, the search's rounds and simulations (``search.json``) and the
  answer's status (``recommendation.json``). Target: at most 120 s on 2 cores. ``--no-loop`` skips it; ``--with-small-hp`` adds the same for
  ``studies/small_high_pressure.toml`` (6 mm, 350 bar; the everyday target: 30 s cold).
  The loop is also given as a ratio to a baseline run in this process just before it and just
  after it: the paper design's tuning (297 full-model step runs, the kind of run most of the
  loop's simulations are) twice side by side, one per core, in a 2-process pool, as the loop's two
  workers run. The machine's speed moves by up to 2x from one day to the next (the same code's
  loop measured 119-210 s cold) and by tens of per cent within minutes (the baseline 7.5 s
  before a loop and 10.4 s after it): the ratio to each baseline is printed, and a wide band
  between them says that the run was measured while the machine's speed moved.

* the package's sweep with ``[design_space] x0 = "free"``: every point of each (A_r0, d,
  bender)'s x0 axis checked against (31)-(34) and counted, and the free x0 rule's point kept per
  (A_r0, d, bender) (:mod:`explorer.analysis.survey.grid_sweep`), one core, on about 10^8 points;
* against a per-point loop in the same run: the same model, constraints and rule point by point
  in plain Python (``math``) on a subsample, and the rule in numpy broadcasting
  (:func:`explorer.physics.constraints.x0_free`) on about 10^6 points;
* and, as the machine's yardstick, a plain compiled loop written here (numba): the per-(A_r0, d)
  quantities hoisted, x0 = x0_lo + t·span and the checks of (31)-(34) per point, the feasible
  points counted (nothing written, no rule): such a loop measured 4.5-6.1e8 points/s on a quiet
  machine, so the ratio of the free sweep to it says where the sweep stands against the target
  when the machine is busy.

Points are grid points, A_r0 × d × x0 × bender. Machines here are shared and noisy: compare the
ratios, and read the load average printed beside them. Target: at least 6e8 points/s on one core.
Usage: python benchmarks/bench_search.py
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numba
import numpy as np

import explorer
from explorer.analysis.control.tuning import TuningSpec, step_tests, tune_system
from explorer.analysis.survey.grid_sweep import build_grid, sweep
from explorer.api import design_system
from explorer.inputs.study import Range
from explorer.inputs.study.requirements import study_requirements
from explorer.inputs.study.tests import resolve_tests
from explorer.physics.constraints import X0_SEAT_MARGIN, x0_free
from explorer.pipeline.executors import warm_worker
from explorer.pipeline.tasks import bench_tests

TARGET = 6e8


def python_loop(study, A, D):
    """The free x0 sweep point by point: (27)-(34) per point of every x0 axis, the rule's x0 kept."""
    stage = study.stage()
    ms, op, oil = stage.main_stage, stage.operating_point, stage.oil
    pP, pT, rho, CD = op.supply_pressure, op.tank_pressure, oil.density, oil.discharge_coefficient
    As, v = ms.A_s, ms.max_velocity
    dF = stage.delta_F
    n = study.design_space.x0_points
    t = [k / (n - 1) for k in range(n)]
    kept = 0
    for a in A:
        pl = pP - 0.5 * rho * (v * As / (CD * a)) ** 2
        pr = pl - dF / As
        q = v * As + CD * a * math.sqrt(2 * (pP - pr) / rho)
        for d in D:
            F0 = math.pi * d * d / 4 * (pP - pT)
            for b in study.benders:
                lo = stage.fail_safe_factor * F0 / b.k_rb
                F_seat = F0 + b.F_b_max / stage.drive_voltage * stage.remnant_voltage
                best, best_x = -math.inf, None
                for tk in t:
                    if pr <= pT:
                        continue
                    xm = q / (CD * math.pi * d * math.sqrt(2 * (pr - pT) / rho))
                    x0 = lo + tk * max(b.L_max - xm - lo, 0.0)
                    ok = (xm + x0 <= b.L_max) and (F0 <= b.F_b_max + b.k_rb * x0) and (4 * xm < d)
                    if ok:
                        s = min((b.L_max - xm - x0) / b.L_max, 1 - F_seat / (b.k_rb * x0), X0_SEAT_MARGIN)
                        if s > best:
                            best, best_x = s, x0
                kept += best_x is not None
    return kept


@numba.njit(cache=False, nogil=True)
def plain_loop(h, operating, d, T, X0lo, L, F, K, F0):
    """Feasible points of the free x0 grid, counted: the yardstick loop (see the module docstring)."""
    n = 0
    for a in range(h.shape[0]):
        if not operating[a]:
            continue
        for j in range(d.shape[0]):
            xm = h[a] / d[j]
            f0 = F0[j]
            meter = 4.0 * xm >= d[j]
            for b in range(L.shape[0]):
                lo = X0lo[j, b]
                span = max(L[b] - xm - lo, 0.0)
                for k in range(T.shape[0]):
                    x0 = lo + T[k] * span
                    n += (xm + x0 <= L[b]) & (f0 <= F[b] + K[b] * x0) & (not meter) & (x0 >= lo)
    return n


def median_time(fn, repeats=5):
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return float(np.median(ts))


def x0_axis_figures() -> dict:
    """points/s of the free x0 sweep, of the per-point Python loop and of the numpy rule, one run."""
    study = explorer.load_study("studies/paper.toml")
    ds = dataclasses.replace(
        study.design_space, x0="free", A_r0=Range(0.05e-6, 0.4e-6, 600), d=Range(0.4e-3, 1.6e-3, 850)
    )
    big = study.replace(design_space=ds)
    nx, nb = ds.x0_points, len(big.benders)
    g = build_grid(big)
    sweep(big, grid=g)  # compile (or load numba's cache) outside the timing
    res = None

    def run():
        nonlocal res
        res = sweep(big, grid=g)

    t_sw = median_time(run)
    plain_args = (
        g.h,
        g.operating,
        g.d,
        g.x0_t,
        np.ascontiguousarray(g.x0[0]),
        g.L_max,
        g.F_b_max,
        g.k_rb,
        g.F_flow0,
    )
    plain_loop(*plain_args)
    t_plain = median_time(lambda: plain_loop(*plain_args))
    A, D = ds.A_r0.values(), ds.d.values()
    A_s, D_s = A[::30], D[::40]
    t_loop = median_time(lambda: python_loop(big, A_s, D_s), repeats=3)
    n_loop = len(A_s) * len(D_s) * nx * nb
    stage = big.stage()
    L = np.array([b.L_max for b in big.benders])
    F = np.array([b.F_b_max for b in big.benders])
    K = np.array([b.k_rb for b in big.benders])
    A_n, D_n = A[::6][:, None, None], D[::10][None, :, None]
    t_np = median_time(lambda: x0_free(stage, A_n, D_n, L, F, K, fail_safe=True, n=nx), repeats=3)
    n_np = A_n.size * D_n.size * nb * nx
    return {
        "points": res.n_points,
        "shape": g.shape,
        "kept": res.n_feasible,
        "sweep_pts_s": res.n_points / t_sw,
        "sweep_s": t_sw,
        "loop_pts_s": n_loop / t_loop,
        "numpy_pts_s": n_np / t_np,
        "plain_pts_s": g.size / t_plain,
    }


ROOT = Path(__file__).resolve().parents[1]
LOOP_TARGET_S = 120.0


#: the 6 mm / 350 bar valve's study: its cold run's target (everyday use), seconds on 2 cores
SMALL_HP_TARGET_S = 30.0


#: the paper's own design (its section 5), the baseline's tuning
PAPER_DESIGN = {"A_r0": "0.1 mm^2", "d": "1 mm", "bender": "CMBR08"}


def _tune_paper_design(_=None) -> tuple[float, int]:
    """One tuning of the paper's design (the paper study's step tests, requirements and
    [tuning]): (seconds, simulations)."""
    study = explorer.load_study(ROOT / "studies" / "paper.toml")
    _, _, system = design_system(study, PAPER_DESIGN)
    tests = resolve_tests(study)
    spec = TuningSpec(**study.tuning.spec_kwargs())
    steps, reqs = step_tests(bench_tests(tests)), study_requirements(study, tests)
    t = time.perf_counter()
    res = tune_system(system, steps, reqs, spec)
    return time.perf_counter() - t, res.n_simulations


def baseline_s(jobs: int = 2) -> tuple[float, int]:
    """The loop's yardstick: ``jobs`` tunings of the paper design side by side, one per worker
    of a ``jobs``-process pool (warmed first): (wall seconds, simulations of each)."""
    with ProcessPoolExecutor(jobs) as pool:
        [f.result() for f in [pool.submit(warm_worker) for _ in range(jobs)]]  # numba's code loaded
        t = time.perf_counter()
        got = list(pool.map(_tune_paper_design, range(jobs)))
        wall = time.perf_counter() - t
    return wall, got[0][1]


def paper_loop_figures(study: str = "studies/paper.toml") -> dict:
    """A study's whole run with its closed loop (default the paper's), fresh output directory,
    2 jobs."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "paper"
        cmd = [
            sys.executable,
            "-m",
            "explorer.cli",
            "run",
            study,
            "--out",
            str(out),
            "--jobs",
            "2",
        ]
        # the console's stage lines, each stamped as it arrives: the loop runs from the first
        # "search: ..." line to the last "search round ..." line (the rest of the run: the sweep
        # before it; the optimiser, the datasheet and the report after it)
        t0 = time.perf_counter()
        stamps = []
        with subprocess.Popen(
            cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
        ) as proc:
            for line in proc.stdout:
                stamps.append((time.perf_counter() - t0, line))
        wall = time.perf_counter() - t0
        starts = [ts for ts, line in stamps if line.startswith("search: ")]
        ends = [ts for ts, line in stamps if line.startswith("search round ")]
        loop = ends[-1] - starts[0] if starts and ends else math.nan
        search = json.loads((out / "search.json").read_text()) if (out / "search.json").is_file() else {}
        rec = (
            json.loads((out / "recommendation.json").read_text())
            if (out / "recommendation.json").is_file()
            else {}
        )
    return {
        "wall_s": wall,
        "loop_s": loop,
        "exit": proc.returncode,
        "search": search,
        "status": rec.get("status"),
        "answer": rec.get("answer"),
    }


def _ratio(seconds: float, before: float, after: float) -> str:
    """``seconds`` in baselines: against their mean, and the band the two give (wide when the
    machine's speed moved during the run: then no single figure is the run's)."""
    lo, hi = sorted((before, after))
    return (
        f"{seconds / (0.5 * (before + after)):.2f} baselines, {seconds / hi:.2f}-{seconds / lo:.2f} "
        f"from the baseline before ({before:.2f} s) and after ({after:.2f} s): the machine's speed moved "
        f"{abs(after - before) / lo:.0%} during the run"
    )


def main():
    if "--no-loop" not in sys.argv:
        b0, n_base = baseline_s()
        g = paper_loop_figures()
        b1, _ = baseline_s()
        s = g["search"]
        print(
            f"paper study, closed loop, cold, --jobs 2: the loop {g['loop_s']:.1f} s (target <= "
            f"{LOOP_TARGET_S:.0f} s: {'meets' if g['loop_s'] <= LOOP_TARGET_S else 'misses'}), the whole run "
            f"{g['wall_s']:.1f} s ({'meets' if g['wall_s'] <= LOOP_TARGET_S else 'misses'}), exit status {g['exit']}; "
            f"{s.get('n_rounds')} rounds, {s.get('simulations')} simulations of a budget of {s.get('budget')}, "
            f"stop: {s.get('stop')}; status {g['status']!r}; load average {os.getloadavg()[0]:.1f}"
        )
        print(
            f"the loop in baselines (2 tunings of the paper design side by side, {n_base} runs each): "
            f"{_ratio(g['loop_s'], b0, b1)}; the whole run {g['wall_s'] / (0.5 * (b0 + b1)):.2f} baselines"
        )
        print(f"answer: {g['answer']}")
        if "--with-small-hp" in sys.argv:  # the 6 mm / 350 bar valve's study, cold (about 200 s)
            g = paper_loop_figures("studies/small_high_pressure.toml")
            b2, _ = baseline_s()
            s = g["search"]
            print(
                f"small_high_pressure study, closed loop, cold, --jobs 2: {g['wall_s']:.1f} s (target <= "
                f"{SMALL_HP_TARGET_S:.0f} s: {'meets' if g['wall_s'] <= SMALL_HP_TARGET_S else 'misses'}), "
                f"{_ratio(g['wall_s'], b1, b2)}, "
                f"exit status {g['exit']}; {s.get('n_rounds')} rounds, {s.get('simulations')} simulations; "
                f"status {g['status']!r}; load average {os.getloadavg()[0]:.1f}"
            )
    f = x0_axis_figures()
    na, nd, nx, nb = f["shape"]
    print(
        f"x0-axis sweep: {f['points']:.3g} points ({na} A_r0 x {nd} d x {nx} x0 x {nb} benders), "
        f"{f['kept']} (A_r0, d, bender) kept with their x0, {f['sweep_s'] * 1e3:.0f} ms; "
        f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores"
    )
    print(f"{'implementation':<52}{'points/s':>12}{'x loop':>10}")
    for name, r in [
        ("per-point loop, plain Python (subsample)", f["loop_pts_s"]),
        ("free x0 rule, numpy broadcast (x0_free, ~1e6 pts)", f["numpy_pts_s"]),
        ("plain compiled loop, hoisted, counts only (yardstick)", f["plain_pts_s"]),
        ("sweep with an x0 axis: compiled, hoisted, one core", f["sweep_pts_s"]),
    ]:
        print(f"{name:<52}{r:>12.3g}{r / f['loop_pts_s']:>10.1f}")
    r = f["sweep_pts_s"]
    print(
        f"free x0 sweep / plain compiled loop: {r / f['plain_pts_s']:.2f} "
        f"(the plain loop measured 4.5-6.1e8 points/s on a quiet machine)"
    )
    print(
        f"target >= {TARGET:.0e} points/s on one core: {'meets' if r >= TARGET else 'misses'} it ({r / TARGET:.2f} of target)"
    )


if __name__ == "__main__":
    main()
