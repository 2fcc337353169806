"""The integrator's linear solves over the nonzero entries of the LU factors, against the same
integrator with dense substitutions (every entry, zeros included, as it was before), on the
paper design's tuning steps (0.3, 0.5, 0.7 and 1 mm, three repeats each), same process.

    python benchmarks/bench_solves.py [--repeats 15]

The dense variant is ``explorer/physics/transient/solver.py`` compiled again as it was before:
its ``_lu_solve`` and ``_stage_solve`` replaced by the dense loops below, with their arguments
of then, the nonzero lists no longer made, and the output filled with NaN up front. The two
are timed alternately and the least of the repetitions is compared (the machines here are
shared: the least is the run least disturbed). Every history and solver counter must be the
same bit for bit, or the script stops.
"""

from __future__ import annotations

import argparse
import importlib.util
import re
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from explorer.physics.transient import StepTest, solver
from explorer.physics.transient import model as M
from explorer.physics.transient.paper import paper_system
from explorer.physics.transient.system import JACOBIAN_STRUCTURE, _output_grid

DENSE = """@njit(cache=False)
def _lu_solve(a, piv, b):
    n = a.shape[0]
    for k in range(n):
        p = piv[k]
        if p != k:
            tmp = b[k]
            b[k] = b[p]
            b[p] = tmp
    for i in range(1, n):
        s = b[i]
        for j in range(i):
            s -= a[i, j] * b[j]
        b[i] = s
    for i in range(n - 1, -1, -1):
        s = b[i]
        for j in range(i + 1, n):
            s -= a[i, j] * b[j]
        b[i] = s / a[i, i]


@njit(cache=False)
def _stage_solve(a, piv, J, b, nd, gh):
    _lu_solve(a, piv, b)
    for i in range(nd, b.size):
        s = b[i]
        for j in range(nd):
            s += J[i, j] * b[j]
        b[i] = gh * s
"""


def _variants() -> tuple:
    """(the integrator as shipped, compiled here; its dense-substitution variant)."""
    src = Path(solver.__file__).read_text().replace("cache=True", "cache=False")
    pattern = r"@njit\(cache=False\)\ndef _lu_solve\(.*?(?=\n\n\n@)"
    pattern2 = r"@njit\(cache=False\)\ndef _stage_solve\(.*?(?=\n\n\n@)"
    dense, n1 = re.subn(pattern, "", src, flags=re.S)
    dense, n2 = re.subn(pattern2, DENSE, dense, flags=re.S)
    calls = r"_stage_solve\(A, piv, (k\d), nd, gh, nzptr, nzidx, nzval, qptr, qidx, qval\)"
    dense, n3 = re.subn(calls, r"_stage_solve(A, piv, J, \1, nd, gh)", dense)
    dense, n4 = re.subn(r"\n +else:\n +_lu_nonzeros\(A, nzptr, nzidx, nzval\)", "", dense)
    dense, n5 = re.subn(r"\n +_quadrature_nonzeros\(J, nd, qptr, qidx, qval\)", "", dense)
    dense, n6 = re.subn(r"Y = np\.empty\(\(nout, n\)\)", "Y = np.full((nout, n), np.nan)", dense)
    if (n1, n2, n3, n4, n5, n6) != (1, 1, 6, 1, 1, 1):
        found = (n1, n2, n3, n4, n5, n6)
        sys.exit(f"bench_solves: solver.py no longer has the lines this variant replaces {found}")
    tmp = Path(tempfile.mkdtemp())
    mods = []
    for name, text in (("shipped", src), ("dense", dense)):
        path = tmp / f"_bench_solver_{name}.py"
        path.write_text(text)
        spec = importlib.util.spec_from_file_location(f"_bench_solver_{name}", path)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        mods.append(mod)
    return tuple(mods)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=15)
    args = ap.parse_args(argv)

    system = paper_system()
    sol = system.solver
    prm, scales = system.pack(), system.scales()
    y0, _ = system.initial_state()
    runs = []
    for step in (0.3e-3, 0.5e-3, 0.7e-3, 1e-3):
        test = StepTest(step)
        runs.append(
            (
                y0,
                0.0,
                test.duration,
                np.asarray(test.breaks, dtype=float),
                _output_grid(test, sol.output_step),
                prm,
                test.pack(),
                sol.rtol,
                sol.atol * scales,
                scales,
                M.N_DYNAMIC,
                *JACOBIAN_STRUCTURE,
                sol.max_step,
                sol.first_step,
                int(sol.max_steps),
            )
        )
    shipped, dense = _variants()
    steps = 0
    for a in runs:
        (Y1, st1), (Y2, st2) = shipped.rodas4(*a), dense.rodas4(*a)
        if not (np.array_equal(Y1, Y2, equal_nan=True) and np.array_equal(st1, st2)):
            sys.exit("bench_solves: the two integrators differ: the nonzero solves are not the dense ones")
        steps += int(st1[1] + st1[2])
    times = {"shipped": [], "dense": []}
    for _ in range(args.repeats):
        for name, mod in (("dense", dense), ("shipped", shipped)):
            t0 = time.perf_counter()
            for a in runs:
                mod.rodas4(*a)
            times[name].append(time.perf_counter() - t0)
    best = {k: min(v) for k, v in times.items()}
    print(
        f"4 step tests of the paper's design, {steps} steps; least of {args.repeats} alternated repetitions:"
    )
    print(f"  dense substitutions:   {best['dense'] * 1e3:7.1f} ms")
    print(f"  over the nonzeros:     {best['shipped'] * 1e3:7.1f} ms")
    print(f"  ratio nonzeros/dense:  {best['shipped'] / best['dense']:.3f} (histories identical bit for bit)")


if __name__ == "__main__":
    main()
