"""The band each full-model metric has over the unknown parameters
(explorer.analysis.control.bands; issue 11)."""

import math

import numpy as np
import pytest

from explorer.analysis.control.bands import band_from_runs, sensitivity_system
from explorer.api import design_system
from explorer.physics.transient import StepTest
from explorer.physics.unknowns import DEFAULT_UNKNOWNS

PAPER_DESIGN = {"A_r0": "0.1 mm^2", "d": "1 mm", "bender": "CMBR08"}


@pytest.mark.slow
def test_paper_band_spans_the_filter_cliff_while_the_largest_opening_is_firm(paper):
    _, _, system = design_system(paper, PAPER_DESIGN)  # the paper's gains, N unknown
    tests = [("0.3mm", StepTest(step=0.3e-3, repeats=1)), ("1mm", StepTest(step=1e-3, repeats=1))]
    res = sensitivity_system(system, tests)
    rise = res.band("0.3mm", "rise_time_ms")
    # the cliff: 3.0 ms at N = 1000 1/s, 10.7 ms at N = 2000 1/s (virgin step)
    assert rise.max > 2 * rise.min
    assert rise.min < 4.0 and rise.max > 10.0
    opening = res.band("1mm", "x_open_max_mm")
    assert opening.min <= opening.nominal <= opening.max
    # the largest opening at 1 mm is held near the valve's stop x_max = 0.05406 mm: firm
    assert opening.max <= 0.05406 * 1.01
    assert (opening.max - opening.min) / opening.nominal < 0.10
    assert res.n_failed == 0 and res.n_simulations == 17 * 2
    assert np.all(np.asarray(res.envelopes["1mm"]["min"]) <= np.asarray(res.envelopes["1mm"]["max"]))


def _band_records(values_by_point):
    return {
        (i, "0.5mm"): {"success": True, "metrics": m, "X_envelope": None} for i, m in values_by_point.items()
    }


def test_bands_name_no_driver_for_a_metric_that_does_not_move_and_never_is_nan():
    unknowns = DEFAULT_UNKNOWNS[:2]
    sample = [{unknowns[0].name: float(i), unknowns[1].name: float(-i)} for i in range(8)]
    pts = {}
    for i in range(-1, 8):
        k = max(i, 0)
        # the paper design's seated null leakage: 0.029229-0.029230 L/min (relative 4e-5, but
        # 1e-6 L/min: the solver's digits, below the 1e-5 L/min floor)
        pts[i] = {
            "q_null_lpm": 0.0292290 + 1.4e-7 * k,
            "q_null_total_lpm": 0.0584571 * (1 + 1e-8 * k),  # relative 1e-7
            "overshoot_pct": 0.0,
            "x_open_max_mm": 1e-8 * k,  # below the 1e-6 mm (1 nm) floor
            "v_max_mps": 0.1 + 0.01 * k,  # moves with the first unknown
            "settling_time_ms": math.nan if i == 3 else 10.0 + k,
            "rise_time_ms": math.nan,
        }
    res = band_from_runs(
        _band_records(pts), [("0.5mm", None)], unknowns, sample, {u.name: 0.0 for u in unknowns}
    )
    for metric in ("q_null_lpm", "q_null_total_lpm", "overshoot_pct", "x_open_max_mm"):
        b = res.band("0.5mm", metric)
        assert b.driver == "" and math.isnan(b.rho), b
    v = res.band("0.5mm", "v_max_mps")
    assert v.driver == unknowns[0].name and v.rho == pytest.approx(1.0)
    settle = res.band("0.5mm", "settling_time_ms")
    assert settle.min == 10.0 and math.isnan(settle.max)  # open band: NaN, as the metric
    rise = res.band("0.5mm", "rise_time_ms")
    assert math.isnan(rise.min) and math.isnan(rise.max)
    assert not any(math.isinf(x) for b in res.bands for x in (b.min, b.max, b.nominal))


def test_band_driver_rank_correlation_is_spearmans():
    """explorer.analysis.control.bands.spearman_rho (a vectorised rank correlation for the thousands of bands of a
    run) equals scipy.stats.spearmanr, ties included."""
    from scipy.stats import spearmanr

    from explorer.analysis.control.bands import spearman_rho

    rng = np.random.default_rng(0)
    for _ in range(100):
        x = rng.random(17)
        y = np.round(rng.random(17) * 5)  # ties, as a quantised metric has
        assert abs(spearman_rho(x, y) - spearmanr(x, y).statistic) < 1e-12


def test_every_metric_of_a_test_at_once_names_the_drivers_one_metric_at_a_time_would():
    """band_from_runs takes every metric of a test at once (one matrix of values, the ranks of
    every column together): its band and driver of each metric, rho to the last bit, are those of
    one metric at a time (min and max of the finite values; ``_driver`` on that metric's values),
    on metrics that move, that do not, with ties, with a failed run or a NaN at one point, and a
    sample with tied unknowns."""
    from explorer.analysis.control import bands as B

    rng = np.random.default_rng(3)
    unknowns = DEFAULT_UNKNOWNS[:4]
    for trial in range(30):
        n = 16
        sample = [
            {u.name: float(rng.integers(0, 4 if trial % 3 == 0 else 1000)) for u in unknowns}
            for _ in range(n)
        ]
        base = rng.random((n + 1, 12))
        base[:, 3] = np.round(base[:, 3] * 3)  # ties
        base[:, 4] = 2.5  # flat
        base[:, 5] = base[:, 0] * 1e-12  # moves below the floor
        base[trial % n, 6] = math.nan  # a NaN at one point
        pts = {i: {f"m{j}_mm": float(base[i + 1, j]) for j in range(12)} for i in range(-1, n)}
        records = _band_records(pts)
        if trial % 4 == 1:
            records[(trial % n, "0.5mm")] = {"success": False, "metrics": {}, "X_envelope": None}
        res = band_from_runs(records, [("0.5mm", None)], unknowns, sample, {u.name: 0.0 for u in unknowns})
        ranked = B._centred_ranks(np.array([[p[u.name] for u in unknowns] for p in sample]))
        for j in range(12):
            m = f"m{j}_mm"
            vals = np.array(
                [
                    float(records[(i, "0.5mm")]["metrics"][m])
                    if records[(i, "0.5mm")]["success"]
                    else math.nan
                    for i in range(n)
                ]
            )
            allv = np.append(vals, records[(-1, "0.5mm")]["metrics"][m])
            fin = allv[np.isfinite(allv)]
            want = (
                B._driver(unknowns, sample, vals, ranked)
                if B._moves(m, fin.min(), fin.max())
                else ("", math.nan)
            )
            b = res.band("0.5mm", m)
            assert (b.min, b.max) == (fin.min(), fin.max()), (trial, m)
            assert b.driver == want[0], (trial, m, b, want)
            assert (math.isnan(b.rho) and math.isnan(want[1])) or b.rho == want[1], (trial, m, b.rho, want[1])
