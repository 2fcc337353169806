"""What the search learns from one design: every value a requirement holds on (every repeat, the
band's worst case), the signed margins, and a requirement's bound relaxed just enough."""

from __future__ import annotations

import math

import pytest

from explorer.analysis.control.bands import Band, BandResult
from explorer.analysis.search import Outcome, outcome_from_runs, relax_requirement, requirement_margin
from explorer.inputs.study.requirements import Requirement

SETTLE = Requirement("settling_time_ms", "0.5mm", max=15.0)
SSE = Requirement("steady_state_error_um", "0.5mm", min=-10.0, max=10.0)
LAG = Requirement("phase_lag_deg", "50Hz", max=45.0)


def test_margins_are_relative_to_the_bound():
    assert requirement_margin(SETTLE, 12.0) == pytest.approx(0.2)
    assert requirement_margin(SETTLE, 18.0) == pytest.approx(-0.2)
    assert requirement_margin(SSE, -12.0) == pytest.approx(-0.2)  # half-width 10
    assert requirement_margin(SSE, 0.0) == pytest.approx(1.0)
    assert requirement_margin(Requirement("x", None, min=3.0), 6.0) == pytest.approx(1.0)
    assert requirement_margin(SETTLE, math.nan) == -math.inf
    assert requirement_margin(SETTLE, None) == -math.inf


def _metrics(settle_last, settle_worst, settle_first=None):
    m = {
        "settling_time_ms": settle_last,
        "settling_time_ms_worst": settle_worst,
        "steady_state_error_um": 1.0,
    }
    if settle_first is not None:
        m["settling_time_ms_first"] = settle_first
    return {"0.5mm": m, "50Hz": {"phase_lag_deg": 30.0}}


def test_only_repeat_two_fails():
    """The last repeat meets 15 ms, the worst (repeat 2) does not: the design fails, and the
    failure names the worst repeat."""
    o = outcome_from_runs(3, _metrics(12.0, 18.0, 11.0), True, (SETTLE, SSE, LAG), simulations=6)
    assert not o.passes((SETTLE, SSE, LAG))
    (f,) = o.failed((SETTLE, SSE, LAG))
    assert (
        f["requirement"] == "settling_time_ms_at_0.5mm"
        and f["where"] == "worst repeat"
        and f["value"] == 18.0
    )
    ok = outcome_from_runs(3, _metrics(12.0, 14.0), True, (SETTLE, SSE, LAG))
    assert ok.passes((SETTLE, SSE, LAG))


def test_band_worst_case_counts():
    band = BandResult(
        [
            Band("0.5mm", "settling_time_ms", 12.0, 11.0, 16.5, "bulk_modulus", 0.9),
            Band("0.5mm", "steady_state_error_um", 1.0, -11.0, 2.0, "", math.nan),
            Band("50Hz", "phase_lag_deg", 30.0, 29.0, 31.0, "", math.nan),
        ],
        (),
        [],
        {},
        0,
        0,
    )
    o = outcome_from_runs(4, _metrics(12.0, 12.5), True, (SETTLE, SSE, LAG), band=band)
    assert o.band
    failed = {f["requirement"]: f for f in o.failed((SETTLE, SSE, LAG))}
    assert set(failed) == {SETTLE.name, SSE.name}
    assert failed[SETTLE.name]["where"] == "band max" and failed[SETTLE.name]["value"] == 16.5
    assert failed[SSE.name]["where"] == "band min" and failed[SSE.name]["value"] == -11.0
    # NaN at the band's worst case (never settled at some sample point) fails
    nan_band = BandResult(
        [Band("0.5mm", "settling_time_ms", 12.0, 11.0, math.nan, "", math.nan)], (), [], {}, 0, 0
    )
    o2 = outcome_from_runs(4, _metrics(12.0, 12.5), True, (SETTLE,), band=nan_band)
    assert not o2.passes((SETTLE,))


def test_failed_simulation_fails_everything():
    o = outcome_from_runs(5, _metrics(1.0, 1.0), {"0.5mm": True, "50Hz": False}, (SETTLE, LAG))
    assert not o.passes((SETTLE, LAG)) and o.margins((SETTLE, LAG)) == [-math.inf, -math.inf]


@pytest.mark.parametrize(
    "req, values, bound",
    [
        (SETTLE, [12.0, 20.31], "<= 20.4"),
        (SETTLE, [12.0, 14.0], "<= 15"),
        (SSE, [-12.34, 3.0], "within ±12.4"),
        (Requirement("x", None, min=3.0), [2.456, 5.0], ">= 2.45"),
        (Requirement("x", None, min=3.0, max=8.0), [2.456, 9.013], "in [2.45, 9.02]"),
        (LAG, [45.0001], "<= 45.1"),
    ],
)
def test_relaxed_bound_admits_every_value(req, values, bound):
    r = relax_requirement(req, values)
    assert r.bound() == bound
    assert all(r.check(v) for v in values)


def test_no_bound_admits_never_settled():
    assert relax_requirement(SETTLE, [12.0, math.nan]) is None


def test_outcome_json_round_trip():
    o = Outcome(7, {"a": {"nominal": 1.0}}, 12, True, "", False)
    assert Outcome(**o.to_json_dict()) == o
