"""Numerics of the full model: converged metrics (tolerances, step size, sampling),
independence of the laminar regularisation, agreement with scipy's stiff solvers, Jacobian sparsity, cached compilation.

"Every metric moves < 1 %": relative to the metric, except for metrics whose value is
physically near zero (an overshoot of 0 %, a steady-state error of a fraction of a
micrometre), where 1 % of the value is below any meaning; those are held to 1 % of a
floor named in ``FLOOR`` (its reason beside it).
"""

import math

import numpy as np
import pytest

from explorer.physics.transient import SineTest, Solver, StepTest, simulate
from explorer.physics.transient import model as M

FLOOR = {
    "overshoot_pct": 1.0,  # 1 % overshoot
    "steady_state_error_um": 5.0,  # 0.5 % of the stroke
    "X_null_um": 5.0,  # 0.5 % of the stroke
    "X_mean_um": 5.0,
    "x_hold_l_um": 1.0,
    "x_hold_r_um": 1.0,
    "x_null_l_um": 1.0,
    "x_null_r_um": 1.0,  # 2 % of x_max
    "phase_lag_deg": 1.0,
    "amplitude_ratio_db": 0.1,  # 1 % in amplitude
    "dp_hold_bar": 1.0,
    "X_null_ripple_um": 5.0,  # 0.5 % of the stroke
    "hold_ripple_um": 5.0,
    "hunting_amplitude_um": 5.0,
}
#: the paper's test signals (Section 5): steps 0 -> s -> 0, 1 mm sines at 50 and 100 Hz
TESTS = {
    "step 0.3 mm": StepTest(0.3e-3, repeats=1),
    "step 0.5 mm": StepTest(0.5e-3, repeats=1),
    "step 0.7 mm": StepTest(0.7e-3, repeats=1),
    "step 1 mm": StepTest(1e-3, repeats=1),
    "sine 50 Hz": SineTest(50.0, null_time=0.0),
    "sine 100 Hz": SineTest(100.0, null_time=0.0),
}


def _moves(a: dict, b: dict) -> dict:
    """Relative change of every metric of ``a`` in ``b`` (NaN in both counts as no change)."""
    out = {}
    for k, va in a.items():
        vb = b[k]
        if math.isnan(va) and math.isnan(vb):
            out[k] = 0.0
            continue
        base = k.removesuffix("_first").removesuffix("_worst")
        out[k] = abs(vb - va) / max(abs(va), FLOOR.get(base, 0.0), 1e-300)
    return out


@pytest.fixture(scope="module")
def base(system):
    return {name: simulate(system, test) for name, test in TESTS.items()}


def _tight(s):
    """Tolerances tightened 100x."""
    return Solver(rtol=s.rtol / 100, atol=s.atol / 100, max_step=s.max_step)


def _fine(s):
    """The largest step (the paper's fixed 1e-4 s) cut to a quarter, the output sampling halved."""
    return Solver(rtol=s.rtol, atol=s.atol, max_step=s.max_step / 4, output_step=s.output_step / 2)


@pytest.mark.parametrize("variant", [_tight, _fine], ids=["tolerances/100", "max_step/4, sampling/2"])
@pytest.mark.parametrize("name", list(TESTS))
def test_metrics_converged_in_the_numerics(system, base, name, variant):
    """The metrics are a property of the model, not of the solver's tolerances or time grid."""
    a, b = base[name], simulate(system, TESTS[name], solver=variant(system.solver))
    assert a.success and b.success
    moves = _moves(a.metrics, b.metrics)
    worst = max(moves, key=moves.get)
    assert moves[worst] < 0.01, f"{worst}: {a.metrics[worst]} -> {b.metrics[worst]}"


@pytest.mark.parametrize("name", list(TESTS))
def test_metrics_independent_of_laminar_transition(system, base, name):
    """Halving every orifice's transition pressure p_cr (p_cr ~ Re_cr^2, so Re_cr / sqrt 2)."""
    half = system.with_(pilot__critical_reynolds=system.pilot.critical_reynolds / math.sqrt(2))
    assert half.transition_pressure(1e-7) == pytest.approx(system.transition_pressure(1e-7) / 2)
    a, b = base[name], simulate(half, TESTS[name])
    moves = _moves(a.metrics, b.metrics)
    worst = max(moves, key=moves.get)
    assert moves[worst] < 0.01, f"{worst}: {a.metrics[worst]} -> {b.metrics[worst]}"


def test_fixed_transition_pressure_option(system, base):
    """A fixed p_cr of 0.1 bar for every orifice instead of the Reynolds rule changes nothing
    that matters either (all pressure drops that carry flow are >> 0.1 bar)."""
    b = simulate(system.with_(pilot__transition_pressure=1e4), TESTS["step 1 mm"])
    moves = _moves(base["step 1 mm"].metrics, b.metrics)
    assert max(moves.values()) < 0.01


def test_rodas_agrees_with_scipy_radau(system, base):
    """Same compiled right-hand side, scipy's Radau IIA at tight tolerance: the trajectories
    agree (0.5 um on X, 0.2 % of p_P) and so do the metrics (1 %)."""
    sol = Solver(method="Radau", rtol=1e-7, atol=1e-8)
    test = StepTest(1e-3, hold_time=10e-3, zero_time=5e-3, repeats=1)
    r = simulate(system, test, solver=sol)
    q = simulate(system, test)
    assert r.success, r.message
    np.testing.assert_allclose(q.Y[:, M.IX], r.Y[:, M.IX], atol=5e-7)
    np.testing.assert_allclose(q.Y[:, M.IPR], r.Y[:, M.IPR], atol=2e-3 * 210e5)
    moves = _moves(r.metrics, q.metrics)
    worst = max(moves, key=moves.get)
    assert moves[worst] < 0.01, f"{worst}: {r.metrics[worst]} -> {q.metrics[worst]}"


def test_jacobian_pattern_covers_finite_differences(system):
    """The structural sparsity used for the coloured Jacobian (model.DEPENDS) contains every
    non-zero of a full finite-difference Jacobian, at states from a 1 mm step (valves
    seated, open, at the stop; spool moving) with both controller splits."""
    pat = M.jacobian_pattern()
    run = simulate(system, StepTest(1e-3, repeats=1))
    for split in ("error", "output"):
        sysx = system.with_(controller__split=split, controller__anti_windup="clamping")
        prm, dem = sysx.pack(), StepTest(1e-3, repeats=1).pack()
        for k in range(0, run.t.size, 97):
            y = run.Y[k].copy()
            f0 = np.empty(M.NY)
            f1 = np.empty(M.NY)
            aux = np.empty(M.NAUX)
            M.rhs(run.t[k], y, prm, dem, f0, aux)
            for j in range(M.NY):
                yj = y.copy()
                yj[j] += 1e-7 * max(abs(y[j]), sysx.scales()[j])
                M.rhs(run.t[k], yj, prm, dem, f1, aux)
                rows = np.nonzero(f1 != f0)[0]
                missing = [M.STATES[i][0] for i in rows if not pat[i, j]]
                assert not missing, f"d({missing})/d({M.STATES[j][0]}) not in DEPENDS"


def test_error_decreases_with_tolerance(system):
    """The integrator converges: the error of X against a 1e-9 reference falls as rtol falls."""
    test = StepTest(1e-3, hold_time=8e-3, zero_time=2e-3, repeats=1)
    ref = simulate(system, test, solver=Solver(rtol=1e-9, atol=1e-10)).Y[:, M.IX]
    errs = []
    for rtol in (1e-3, 1e-5, 1e-7):
        y = simulate(system, test, solver=Solver(rtol=rtol, atol=rtol / 10)).Y[:, M.IX]
        errs.append(np.abs(y - ref).max())
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 1e-8  # 10 nm


def test_compiled_functions_are_cached():
    """numba's on-disk cache is on for every compiled function of the model (CI starts cold
    once, then reuses)."""
    import importlib

    S = importlib.import_module("explorer.physics.transient.system")
    solver = importlib.import_module("explorer.physics.transient.solver")

    for f in (
        M.rhs,
        M.orifice_flow,
        M.demand,
        M.piezo_valve_flows,
        M.main_stage_flow,
        solver.rodas4,
        solver._lu_factor,
        solver._lu_nonzeros,
        solver._quadrature_nonzeros,
        solver._lu_solve,
        solver._stage_solve,
        S._aux_history,
        S._metric_aux,
    ):
        assert f._cache.__class__.__name__ == "FunctionCache"


def _dense_stage_solve(a, piv, J, b, nd, gh):
    """The stage solve with every term of the substitutions, zeros included (the integrator's
    before it skipped the zero entries of the factors), as the reference."""
    n = a.shape[0]
    for k in range(n):
        p = piv[k]
        if p != k:
            b[k], b[p] = b[p], b[k]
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
    for i in range(nd, b.size):
        s = b[i]
        for j in range(nd):
            s += J[i, j] * b[j]
        b[i] = gh * s


def test_stage_solve_over_the_nonzeros_is_the_dense_solve_bit_for_bit():
    """The substitutions run over the nonzero entries of the LU factors only: on matrices of
    the model's sparsity (I/(gamma h) - J, J on ``jacobian_pattern``, entries over 12 decades
    so that the pivoting swaps rows and fills in, some pattern entries exactly 0), the solution
    is the dense substitution's, bit for bit, and so is the quadrature rows' substitution."""
    from numba import njit

    from explorer.physics.transient import solver

    dense = njit(_dense_stage_solve)
    pat = M.jacobian_pattern()
    n, nd = M.NY, M.N_DYNAMIC
    rng = np.random.default_rng(7)
    swapped = filled = 0
    for trial in range(200):
        J = np.where(pat, rng.normal(size=pat.shape) * 10.0 ** rng.uniform(-3, 9, size=pat.shape), 0.0)
        J[pat & (rng.random(pat.shape) < 0.1)] = 0.0  # a structural entry that happens to be 0
        gh = 10.0 ** rng.uniform(-6, -3)
        A = -J[:nd, :nd]  # as the integrator builds it (its zeros are -0.0)
        A[np.diag_indices(nd)] += 1.0 / gh
        nnz = np.count_nonzero(A)
        piv = np.empty(nd, dtype=np.int64)
        assert solver._lu_factor(A, piv)
        swapped += int((piv != np.arange(nd)).any())
        filled += int(np.count_nonzero(A) > nnz)
        nzptr, nzidx, nzval = np.empty(2 * nd + 1, np.int64), np.empty(nd * nd, np.int64), np.empty(nd * nd)
        nq = (n - nd) * nd
        qptr, qidx, qval = np.empty(n - nd + 1, np.int64), np.empty(nq, np.int64), np.empty(nq)
        solver._lu_nonzeros(A, nzptr, nzidx, nzval)
        solver._quadrature_nonzeros(J, nd, qptr, qidx, qval)
        for _ in range(3):
            b = rng.normal(size=n) * 10.0 ** rng.uniform(-6, 6, size=n)
            ref, got = b.copy(), b.copy()
            dense(A, piv, J, ref, nd, gh)
            solver._stage_solve(A, piv, got, nd, gh, nzptr, nzidx, nzval, qptr, qidx, qval)
            assert np.array_equal(got, ref), (trial, np.flatnonzero(got != ref))
    assert swapped > 150 and filled > 150  # most trials pivot and fill in


@pytest.mark.parametrize(
    "change",
    [
        {"oil__bulk_modulus": 1.2e9},
        {"oil__bulk_modulus": 1.8e9},
        {"oil__polytropic_index": 1.0},
        {"oil__air_fraction": 0.01},
    ],
)
def test_unprinted_oil_parameters_hardly_matter(system, base, change):
    """E0 and gamma are not printed in the paper (README: defaults 1.5 GPa, 1.4). Over the
    plausible range the 1 mm step's rise time moves < 2 % and its largest velocity < 3 %:
    the design's ranking does not hinge on them."""
    a = base["step 1 mm"].metrics
    b = simulate(system.with_(**change), TESTS["step 1 mm"]).metrics
    assert abs(b["rise_time_ms"] / a["rise_time_ms"] - 1) < 0.02
    assert abs(b["v_max_mps"] / a["v_max_mps"] - 1) < 0.03


#: the cyclic tests as the pipeline runs them by default (issue 10): three repeats of each
#: step (metrics of the last, the first and the worst repeat; hunting detector; null leakage
#: after the last return) and the sines with their return to zero and null hold
CYCLIC = {
    "step 0.3 mm x3": StepTest(0.3e-3),
    "step 0.7 mm x3": StepTest(0.7e-3),
    "step 1 mm x3": StepTest(1e-3),
    "sine 100 Hz + null": SineTest(100.0),
}


@pytest.fixture(scope="module")
def base_cyclic(system):
    return {name: simulate(system, test) for name, test in CYCLIC.items()}


def _tight_fine(s):
    """Tolerances tightened 100x and the output sampling halved at once."""
    return Solver(rtol=s.rtol / 100, atol=s.atol / 100, max_step=s.max_step, output_step=s.output_step / 2)


@pytest.mark.parametrize("name", list(CYCLIC))
def test_cyclic_metrics_converged_in_the_numerics(system, base_cyclic, name):
    """The new metrics (every repeat's, hunting amplitude and frequency, settling time, null
    leakage after the last return, after the sine) are a property of the model: tolerances
    tightened 100x with the output sampling halved move none by more than 1 % (floors as
    above), and the hunting flag does not flip."""
    a, b = base_cyclic[name], simulate(system, CYCLIC[name], solver=_tight_fine(system.solver))
    assert a.success and b.success
    for k, v in a.metrics.items():
        if isinstance(v, bool):
            assert b.metrics[k] == v, k
    moves = _moves(a.metrics, b.metrics)
    worst = max(moves, key=moves.get)
    assert moves[worst] < 0.01, f"{worst}: {a.metrics[worst]} -> {b.metrics[worst]}"
