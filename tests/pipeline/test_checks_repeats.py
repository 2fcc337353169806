"""Every repeat counts: a step requirement holds only if it holds on every repeat of the step
test; requirements.csv names the repeat that failed. The metrics here are written by hand (a
step test of three repeats whose second alone fails), independent of the simulator."""

import math

import pandas as pd

from explorer.inputs.study.requirements import FAILED, MET, NOT_REACHED, Requirement
from explorer.physics.transient.metrics import _worst, _worst_repeat
from explorer.pipeline.checks import checked_value, design_status, design_verdicts, failed_requirements
from explorer.pipeline.confirmation import VERDICT_COLUMNS, confirm, confirm_verdicts
from explorer.pipeline.tasks import Task


def _step_record(per_repeat: dict) -> dict:
    """A step test's metrics as the simulator reports them, from per-repeat values: the plain
    names the last repeat's, _first the first's, _worst the largest, _worst_repeat its number."""
    out = {"repeats": len(next(iter(per_repeat.values())))}
    for name, values in per_repeat.items():
        out[name] = values[-1]
        out[f"{name}_first"] = values[0]
        worst = max(range(len(values)), key=lambda i: (math.isnan(values[i]), values[i]))
        out[f"{name}_worst"] = values[worst]
        out[f"{name}_worst_repeat"] = worst + 1
    return out


# repeat 2 alone hunts 24 um and settles in 20 ms; repeats 1 and 3 are within the bounds
METRICS = {
    "0.5mm": _step_record(
        {
            "hold_ripple_um": [6.0, 24.0, 5.0],
            "settling_time_ms": [12.0, 20.0, 11.0],
            "rise_time_ms": [5.0, 4.0, 4.0],
        }
    ),
    "50Hz": {"phase_lag_deg": 30.0},
}
SUCCESS = {"0.5mm": True, "50Hz": True}
REQS = (
    Requirement("hold_ripple_um", "0.5mm", max=10.0),
    Requirement("settling_time_ms", "0.5mm", max=15.0),
    Requirement("rise_time_ms", "0.5mm", max=7.0),
    Requirement("phase_lag_deg", "50Hz", max=45.0),
)


def test_only_repeat_2_fails_and_is_named():
    v = {x["requirement"]: x for x in design_verdicts(METRICS, SUCCESS, REQS)}
    ripple = v["hold_ripple_um_at_0.5mm"]
    assert ripple["verdict"] == FAILED
    assert ripple["value"] == 24.0 and ripple["repeat"] == 2
    assert "repeat 2 of 3" in ripple["detail"]
    settle = v["settling_time_ms_at_0.5mm"]
    assert settle["verdict"] == FAILED and settle["value"] == 20.0 and settle["repeat"] == 2
    # the last repeat (the plain columns) would have passed both: the worst repeat decides
    assert METRICS["0.5mm"]["hold_ripple_um"] <= 10.0 and METRICS["0.5mm"]["settling_time_ms"] <= 15.0
    assert v["rise_time_ms_at_0.5mm"]["verdict"] == MET and v["rise_time_ms_at_0.5mm"]["value"] == 5.0
    assert v["rise_time_ms_at_0.5mm"]["repeat"] == 1  # its worst is the virgin step's
    assert v["phase_lag_deg_at_50Hz"]["verdict"] == MET and v["phase_lag_deg_at_50Hz"]["repeat"] is None
    status = design_status(True, list(v.values()))
    assert status == "fail"
    assert failed_requirements(list(v.values())) == [
        "hold_ripple_um_at_0.5mm: 24 not <= 10 (repeat 2 of 3)",
        "settling_time_ms_at_0.5mm: 20 not <= 15 (repeat 2 of 3)",
    ]


def test_first_requirement_checks_the_virgin_step_alone():
    r = Requirement("hold_ripple_um_first", "0.5mm", max=10.0)
    (v,) = design_verdicts(METRICS, SUCCESS, (r,))
    assert v["verdict"] == MET and v["value"] == 6.0 and v["repeat"] == 1
    r = Requirement("hold_ripple_um_first", "0.5mm", max=5.5)
    (v,) = design_verdicts(METRICS, SUCCESS, (r,))
    assert v["verdict"] == FAILED and "repeat 1 of 3, the virgin step" in v["detail"]


def test_a_never_settled_repeat_fails_whatever_the_others():
    m = {"1mm": _step_record({"settling_time_ms": [9.0, math.nan, 8.0]})}
    (v,) = design_verdicts(m, {"1mm": True}, (Requirement("settling_time_ms", "1mm", max=15.0),))
    assert v["verdict"] == NOT_REACHED and v["repeat"] == 2 and "never settled (repeat 2 of 3)" == v["detail"]


def test_no_pass_with_a_worst_metric_outside_its_bound():
    """Whatever the last and first repeats say, a design passes only when every _worst is in bound."""
    for per_rep in ([1.0, 12.0, 1.0], [12.0, 1.0, 1.0], [1.0, 1.0, 12.0], [1.0, 2.0, 3.0]):
        m = {"0.3mm": _step_record({"overshoot_pct": per_rep})}
        verdicts = design_verdicts(m, {"0.3mm": True}, (Requirement("overshoot_pct", "0.3mm", max=10.0),))
        passed = design_status(True, verdicts) == "pass"
        assert passed == (m["0.3mm"]["overshoot_pct_worst"] <= 10.0), per_rep


def test_a_record_without_the_repeat_number_still_names_first_or_last():
    m = _step_record({"hold_ripple_um": [30.0, 2.0, 3.0]})
    del m["hold_ripple_um_worst_repeat"]
    assert checked_value(m, "hold_ripple_um") == (30.0, 1, 3)


def test_requirements_csv_names_the_repeat():
    tasks = [Task("k05", 1, "0.5mm", None, None), Task("k50", 1, "50Hz", None, None)]
    results = {
        "k05": {"success": True, "metrics": METRICS["0.5mm"]},
        "k50": {"success": True, "metrics": METRICS["50Hz"]},
    }
    ranked = pd.DataFrame(
        [
            {
                "rank": 1,
                "bender": "CMBR08",
                "A_r0_mm2": 0.1,
                "d_mm": 1.0,
                "x0_mm": 0.058,
                "x_max_mm": 0.054,
                "qvr_max_lpm": 1.19,
                "stroke_margin_um": 10.0,
                "force_margin_N": 1.0,
                "q_null_lpm": 0.01,
                "pareto_rank": 1,
            }
        ]
    )
    table = confirm_verdicts(ranked, results, tasks, REQS)
    assert list(table.columns) == VERDICT_COLUMNS
    row = table[table["requirement"] == "hold_ripple_um_at_0.5mm"].iloc[0]
    assert row["verdict"] == FAILED and int(row["repeat"]) == 2 and row["value"] == 24.0
    assert pd.isna(table[table["test"] == "50Hz"]["repeat"].iloc[0])
    confirmed = confirm(ranked, results, tasks, REQS)
    assert confirmed["confirmed_status"].iloc[0] == "fail"
    assert "repeat 2 of 3" in confirmed["failed_requirements"].iloc[0]


def test_worst_repeat_matches_worst():
    for how, vals, k in (
        ("max", [1.0, 3.0, 2.0], 2),
        ("max", [1.0, math.nan, math.nan], 2),
        ("abs", [1.0, -5.0, 4.0], 2),
        ("any", [False, False, True], 3),
        ("max", [2.0, 2.0, 2.0], 1),
    ):
        assert _worst_repeat(vals, how) == k
        w = _worst(vals, how)
        assert (math.isnan(w) and math.isnan(vals[k - 1])) or w == vals[k - 1]


def test_repeat_numbers_read_back_as_floats_are_whole():
    m = {"0.5mm": {**METRICS["0.5mm"], "repeats": 3.0, "hold_ripple_um_worst_repeat": 2.0}}
    (v,) = design_verdicts(m, SUCCESS, (REQS[0],))
    assert v["repeat"] == 2 and isinstance(v["repeat"], int) and v["detail"].endswith("(repeat 2 of 3)")
