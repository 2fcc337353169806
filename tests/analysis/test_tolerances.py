"""Tolerances and yield (issue 12): the compiled yield against a plain numpy Monte Carlo written
here from the paper's equations, the nominal limit, the percentiles, the study section."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from helpers.design_core import design_core_samples
from hypothesis import given, settings
from hypothesis import strategies as st

from explorer.analysis.robust.tolerances import (
    DEFAULT_TOLERANCES,
    Tolerances,
    draw_samples,
    parse_tolerances,
    tolerances_to_dict,
    yield_arrays,
    yield_attribution,
)
from explorer.core.errors import StudyError
from explorer.inputs.catalog import load_catalog
from explorer.physics.constraints import Stage, evaluate_arrays

CAT = load_catalog()
BENDERS = list(CAT)
IDX = {b.name: i for i, b in enumerate(BENDERS)}


def _mc_yield(A_r0, d, bender, x0, n=100_000, seed=1):
    """Plain Monte Carlo of eqs (27)-(34) of Tamburrano et al. 2020 with the default spreads,
    written independently of explorer (the paper's stage: Table 2)."""
    rng = np.random.default_rng(seed)
    b = CAT[bender]
    Ds, bw, Xm, v, C, th = 7e-3, 10e-3, 1e-3, 0.25, 10.0, math.radians(69.0)
    pT, rho = 1e5, 851.0
    As = math.pi * Ds**2 / 4
    Cd = 0.7 * (1 + 0.03 * rng.standard_normal(n))
    pP = 210e5 * (1 + 0.01 * rng.standard_normal(n))
    A = A_r0 * (1 + 0.03 * rng.standard_normal(n))
    dd = d + 2e-6 * rng.standard_normal(n)
    xs = np.maximum(x0 + rng.uniform(-3e-6, 3e-6, n), 0.0)
    L = b.L_max * (1 + 0.1 * rng.standard_normal(n))
    Fb = b.F_b_max * (1 + 0.1 * rng.standard_normal(n))
    K = b.k_rb * (1 + 0.1 * rng.standard_normal(n))
    dF = Cd**2 * bw * Xm * (pP - pT) * math.cos(th) + C * v  # (27)
    pl = pP - rho / 2 * (v * As / (Cd * A)) ** 2  # (28)
    pr = pl - dF / As  # (27)
    op = pr > pT
    q = v * As + Cd * A * np.sqrt(2 * (pP - pr) / rho)  # (30)
    xmax = q / (Cd * math.pi * dd * np.sqrt(2 * np.maximum(pr - pT, 1e-30) / rho))  # (29)
    F0 = math.pi * dd**2 / 4 * (pP - pT)
    ok = op & (xmax + xs <= L) & (F0 <= Fb + K * xs) & (4 * xmax < dd) & (K * xs >= F0)  # (31)-(34)
    sm = np.where(op, L - xmax - xs, -np.inf)
    return ok.mean(), np.percentile(sm, 5)


def _stage():
    return Stage()


def _designs():
    st = _stage()
    xfs = lambda d, b: float(st.x0_failsafe(d, CAT[b].k_rb))  # noqa: E731
    return [
        (0.1e-6, 1.0e-3, "CMBR08", xfs(1.0e-3, "CMBR08")),  # the paper's design
        (0.165e-6, 0.75e-3, "CMBR08", xfs(0.75e-3, "CMBR08")),  # the robust side of the front
        (0.2e-6, 0.45e-3, "CMBR07", xfs(0.45e-3, "CMBR07")),
    ]  # small bore, soft bender


def test_yield_matches_plain_monte_carlo():
    tol = dataclasses.replace(Tolerances(), samples=4096)
    st = _stage()
    ds = _designs()
    o = yield_arrays(
        st,
        BENDERS,
        [x[0] for x in ds],
        [x[1] for x in ds],
        [IDX[x[2]] for x in ds],
        [x[3] for x in ds],
        tol,
        fail_safe=True,
    )
    S = int(o["n_samples"][0])
    for i, (A, d, b, x0) in enumerate(ds):
        y_mc, p05_mc = _mc_yield(A, d, b, x0)
        # sampling error of both estimates (the QMC one bounded by plain MC's)
        err = 4 * math.sqrt(max(y_mc * (1 - y_mc), 1e-4) * (1 / 100_000 + 1 / S))
        assert abs(o["yield"][i] - y_mc) <= err, (b, d, o["yield"][i], y_mc, err)
        # 5th percentile of the stroke margin within 1 um (its sampling error is ~0.3 um here)
        assert abs(o["stroke_margin_p05"][i] - p05_mc) <= 1e-6, (o["stroke_margin_p05"][i], p05_mc)


def test_no_spread_gives_the_nominal_answer():
    st = _stage()
    zero = dataclasses.replace(
        Tolerances(), items=tuple(dataclasses.replace(t, value=0.0) for t in DEFAULT_TOLERANCES), samples=64
    )
    A = np.array([0.1e-6, 0.1e-6, 0.05e-6, 0.2e-6])
    d = np.array([1e-3, 1.6e-3, 1e-3, 0.8e-3])
    b = np.array([IDX["CMBR08"], IDX["CMBR08"], IDX["CMBR08"], IDX["CMBR03"]])
    x0 = np.array([float(st.x0_failsafe(dd, BENDERS[bb].k_rb)) for dd, bb in zip(d, b)])
    o = yield_arrays(st, BENDERS, A, d, b, x0, zero, fail_safe=False)
    L = np.array([BENDERS[i].L_max for i in b])
    F = np.array([BENDERS[i].F_b_max for i in b])
    K = np.array([BENDERS[i].k_rb for i in b])
    nom = evaluate_arrays(st, A, d, L, F, K, x0, fail_safe=False)
    np.testing.assert_array_equal(o["yield"], nom["feasible"].astype(float))
    ok = nom["feasible"]
    np.testing.assert_allclose(o["stroke_margin_p05"][ok], nom["stroke_margin"][ok], rtol=1e-12)
    np.testing.assert_allclose(o["force_margin_p05"], nom["force_margin"], rtol=1e-12)


@pytest.mark.parametrize(
    "d, x0_factor, q_max",
    [(0.8e-3, 1.0, None), (0.8e-3, 1.0, 0.05 / 6e4), (1.0e-3, 1.0, 0.05 / 6e4), (0.9e-3, 1.35, 0.05 / 6e4)],
)
def test_percentiles_and_counts_match_numpy_on_the_same_samples(d, x0_factor, q_max):
    """The compiled loop against design.evaluate_arrays (whose q_null solves the floating
    valve's force balance by bisection) on the same samples, with and without the null check."""
    st = Stage(bore_exponent=0.0)  # the closed-form null check leaves the bore limit out
    tol = dataclasses.replace(Tolerances(), samples=512, q_null_max=q_max)
    s = draw_samples(tol, st, BENDERS)
    A, b = 0.12e-6, IDX["CMBR08"]
    x0 = x0_factor * float(st.x0_failsafe(d, BENDERS[b].k_rb))
    o = yield_arrays(st, BENDERS, [A], [d], [b], [x0], tol, fail_safe=True, samples=s)
    # the same samples through design.evaluate_arrays, one stage per sample
    ok, sm, fm = design_core_samples(st, BENDERS, A, d, b, x0, s, q_max)
    assert o["yield"][0] == pytest.approx(np.mean(ok), abs=1.5 / s.n)  # one sample at a bisection tie
    if q_max is not None:
        assert 0 < o["fail_null_leakage"][0] or o["yield"][0] == pytest.approx(np.mean(ok), abs=1e-12)
    assert o["stroke_margin_p05"][0] == pytest.approx(np.percentile(sm, 5), rel=1e-9)
    assert o["force_margin_p05"][0] == pytest.approx(np.percentile(fm, 5), rel=1e-9)


def test_samples_are_seeded_and_sobol_rounds_to_a_power_of_two():
    st = _stage()
    t = dataclasses.replace(Tolerances(), samples=1000)
    assert t.n_samples == 1024
    a, b = draw_samples(t, st, BENDERS), draw_samples(t, st, BENDERS)
    np.testing.assert_array_equal(a.u, b.u)
    lhs = dataclasses.replace(t, method="lhs")
    assert draw_samples(lhs, st, BENDERS).n == 1000


def test_attribution_names_the_stroke_spread_for_a_stroke_limited_design():
    st = _stage()
    tol = dataclasses.replace(Tolerances(), samples=1024)
    d = 1e-3  # the paper's design: 3 um of nominal stroke margin
    x0 = float(st.x0_failsafe(d, CAT["CMBR08"].k_rb))
    att = yield_attribution(st, BENDERS, [0.1e-6], [d], [IDX["CMBR08"]], [x0], tol, fail_safe=True)
    assert att["worst"][0] == "L_max"
    assert att["without"]["L_max"][0] > att["yield"][0] + 0.15


def test_tolerances_section_parses_round_trips_and_rejects_bad_input():
    tol = parse_tolerances(
        {
            "d": {"sd": "3 um"},
            "x0": {"plus_minus": "5 um"},
            "A_r0": {"rel_sd": 0.05},
            "samples": 256,
            "benders": {"CMBR08": {"L_max": {"rel_sd": 0.05}}},
        },
        "s.toml",
        CAT.names,
    )
    assert tol.get("d").value == pytest.approx(3e-6) and tol.get("x0").kind == "plus_minus"
    assert tol.for_bender("CMBR08", "L_max").value == 0.05 and tol.for_bender("CMBR07", "L_max").value == 0.10
    again = parse_tolerances(tolerances_to_dict(tol), "s.json", CAT.names)
    assert [(t.parameter, t.kind, t.value) for t in again.items] == [
        (t.parameter, t.kind, t.value) for t in tol.items
    ]
    assert again.for_bender("CMBR08", "L_max").value == 0.05
    bad = [
        ({"d": {"rel_sd": 0.1}}, "not allowed for d"),
        ({"L_max": {"sd": "2 um"}}, "rel_sd or rel_plus_minus"),
        ({"d": {"sdd": "2 um"}}, "did you mean 'sd'"),
        ({"d": "2 um"}, "write one of"),
        ({"dd": {"sd": "2 um"}}, "unknown key 'dd'"),
        ({"d": {"sd": "2 bar"}}, "[tolerances].d.sd"),
        ({"benders": {"CMBR99": {"L_max": {"rel_sd": 0.1}}}}, "unknown bender"),
        ({"samples": 3}, "from 16"),
        ({"method": "mc"}, "'sobol' or 'lhs'"),
    ]
    for table, text in bad:
        with pytest.raises(StudyError) as exc:
            parse_tolerances(table, "s.toml", CAT.names)
        assert text in str(exc.value) and "s.toml" in str(exc.value)
        assert "\n" not in str(exc.value)


@settings(max_examples=300, deadline=None)
@given(
    buf=st.lists(
        st.one_of(st.floats(-1e3, 1e3), st.sampled_from([0.0, 1.0, -np.inf])), min_size=1, max_size=200
    ),
    data=st.data(),
)
def test_margin_order_statistics_are_those_of_a_sort(buf, data):
    """The yield kernel's percentile order statistics (a quickselect, not numba's np.partition)
    are the lo-th and hi-th values of the sorted buffer, ties and -inf (no operating point) included."""
    from explorer.analysis.robust.tolerances import _order_pair

    a = np.array(buf, dtype=float)
    lo = data.draw(st.integers(0, a.size - 1))
    hi = data.draw(st.sampled_from(sorted({lo, min(lo + 1, a.size - 1)})))
    out = np.zeros((1, 2))
    _order_pair(a.copy(), lo, hi, out, 0)
    srt = np.sort(a)
    assert out[0, 0] == srt[lo] and out[0, 1] == srt[hi]
