"""Wall time of one 40 ms step test (0 -> 1 mm at t = 0, back to 0 at 20 ms) of the
paper's design: the compiled RODAS integrator against scipy.integrate.solve_ivp(BDF)
with a plain Python/numpy right-hand side of the same model, same run.

Accuracy of each run: largest |X - X_ref| and |p_r - p_r,ref| over the run and the largest
relative change of the step metrics against a tight-tolerance reference (RODAS at
rtol 1e-9, itself checked against scipy's Radau in tests/physics/transient/test_solver_numerics.py).

    python benchmarks/bench_transient.py [--repeats 20] [--skip-python]

Compilation is excluded (numba's on-disk cache; the first call compiles or loads it and is
timed separately). Run on one core for the real-time factor, e.g. ``taskset -c 0``.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from explorer.physics.transient import StepTest, simulate
from explorer.physics.transient import model as M
from explorer.physics.transient.metrics import common_metrics, step_metrics
from explorer.physics.transient.paper import paper_system
from explorer.physics.transient.solver import rodas4, solve_scipy
from explorer.physics.transient.system import JACOBIAN_STRUCTURE, _aux_history, _output_grid

KEYS = (
    "rise_time_ms",
    "overshoot_pct",
    "settling_time_ms",
    "x_open_max_r_mm",
    "v_max_mps",
    "qv_max_lpm",
    "q_null_lpm",
    "Q_setpoint_lpm",
)


def _metrics(system, test, t, Y, prm, dem):
    aux = _aux_history(t, Y, prm, dem)
    h = {"t": t}
    h.update({name: Y[:, i] for i, (name, *_r) in enumerate(M.STATES)})
    h.update({name: aux[:, i] for i, (name, *_r) in enumerate(M.AUX)})
    m = common_metrics(t, h)
    m.update(step_metrics(t, h, test))
    return m


def _worst(m, ref):
    out = 0.0
    for k in KEYS:
        a, b = m[k], ref[k]
        if math.isnan(a) and math.isnan(b):
            continue
        out = max(out, abs(a - b) / max(abs(b), 1.0 if k == "overshoot_pct" else 1e-300))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--skip-python", action="store_true", help="skip the (slow) plain-Python BDF run")
    args = ap.parse_args(argv)

    system = paper_system()
    test = StepTest(1e-3)
    sol = system.solver
    t = _output_grid(test, sol.output_step)
    prm, dem = system.pack(), test.pack()
    breaks = np.asarray(test.breaks)
    scales = system.scales()
    y0, _ = system.initial_state()

    def run_rodas(rtol, atol):
        return rodas4(
            y0,
            0.0,
            test.duration,
            breaks,
            t,
            prm,
            dem,
            rtol,
            atol * scales,
            scales,
            M.N_DYNAMIC,
            *JACOBIAN_STRUCTURE,
            sol.max_step,
            sol.first_step,
            int(sol.max_steps),
        )

    t0 = time.perf_counter()
    run_rodas(sol.rtol, sol.atol)
    first = time.perf_counter() - t0
    Yref, _ = run_rodas(1e-9, 1e-10)
    mref = _metrics(system, test, t, Yref, prm, dem)

    def report(name, wall, Y, stats_text):
        m = _metrics(system, test, t, Y, prm, dem)
        dx = np.abs(Y[:, M.IX] - Yref[:, M.IX]).max()
        dp = np.abs(Y[:, M.IPR] - Yref[:, M.IPR]).max()
        print(
            f"{name:<44} {wall * 1e3:10.2f} ms  RTF {wall / test.duration:8.3f}   "
            f"max|dX| {dx * 1e6:8.4f} um  max|dp_r| {dp * 1e-5:8.4f} bar  "
            f"worst metric {_worst(m, mref) * 100:7.3f} %   {stats_text}"
        )
        return wall

    print(f"40 ms step test, paper design; first call (compile or cache load): {first:.2f} s")
    print(
        f"reference: RODAS rtol 1e-9 atol 1e-10 (fractions of state scales); "
        f"rise {mref['rise_time_ms']:.3f} ms, overshoot {mref['overshoot_pct']:.3f} %, "
        f"v_max {mref['v_max_mps']:.4f} m/s, x_open_max_r {mref['x_open_max_r_mm']:.5f} mm"
    )
    print(f"{'run':<44} {'wall':>13}  {'':12} accuracy against the reference")

    walls = {}
    for rtol, atol in ((sol.rtol, sol.atol), (1e-6, 1e-7)):
        best = math.inf
        for _ in range(args.repeats):
            t1 = time.perf_counter()
            Y, st = run_rodas(rtol, atol)
            best = min(best, time.perf_counter() - t1)
        walls[("rodas", rtol)] = report(
            f"RODAS (compiled) rtol {rtol:g} atol {atol:g}",
            best,
            Y,
            f"steps {int(st[1])} rejected {int(st[2])} rhs {int(st[3])}",
        )
    best = math.inf
    for _ in range(max(args.repeats // 2, 1)):
        t1 = time.perf_counter()
        simulate(system, test)
        best = min(best, time.perf_counter() - t1)
    print(
        f"{'  simulate() end to end, default tolerances':<44} {best * 1e3:10.2f} ms  "
        f"(initial state + integration + auxiliary outputs + metrics)"
    )

    for rtol, atol in ((sol.rtol, sol.atol), (1e-6, 1e-7)):
        t1 = time.perf_counter()
        Y, st, msg = solve_scipy(
            "BDF", y0, 0.0, test.duration, breaks, t, prm, dem, rtol, atol * scales, sol.max_step
        )
        w = time.perf_counter() - t1
        walls[("bdf-numba", rtol)] = report(
            f"solve_ivp BDF, compiled rhs, rtol {rtol:g}", w, Y, f"rhs {int(st[3])} jac {int(st[4])}"
        )
    if not args.skip_python:
        for rtol, atol in ((sol.rtol, sol.atol), (1e-6, 1e-7)):
            t1 = time.perf_counter()
            Y, st, msg = solve_scipy(
                "BDF",
                y0,
                0.0,
                test.duration,
                breaks,
                t,
                prm,
                dem,
                rtol,
                atol * scales,
                sol.max_step,
                fun=M.rhs.py_func,
            )
            w = time.perf_counter() - t1
            walls[("bdf-python", rtol)] = report(
                f"solve_ivp BDF, plain numpy rhs, rtol {rtol:g}", w, Y, f"rhs {int(st[3])} jac {int(st[4])}"
            )
        for rtol in (sol.rtol, 1e-6):
            print(
                f"ratio BDF(plain rhs) / RODAS at rtol {rtol:g}: "
                f"{walls[('bdf-python', rtol)] / walls[('rodas', rtol)]:.0f}x"
            )
    for rtol in (sol.rtol, 1e-6):
        print(
            f"ratio BDF(compiled rhs) / RODAS at rtol {rtol:g}: "
            f"{walls[('bdf-numba', rtol)] / walls[('rodas', rtol)]:.0f}x"
        )
    target = walls[("rodas", sol.rtol)]
    print(
        f"target: converged 40 ms step in < 10 ms on one core: {target * 1e3:.2f} ms "
        f"({'met' if target < 10e-3 else 'NOT met'})"
    )


if __name__ == "__main__":
    main()
