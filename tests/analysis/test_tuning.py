"""Each design's own controller (explorer.analysis.control.tuning, through explorer.tune; issue 11).

The requirements are the study's defaults (explorer.inputs.study.requirements); a tuned controller's
verdict is re-checked here by simulating it again, not taken from the tuner's own score."""

import dataclasses
import math
import re
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

import explorer
from explorer.analysis.control.tuning import (
    TuningSpec,
    scan_points,
    score_metrics,
    step_tests,
    tighten,
    tune_system,
)
from explorer.api import design_system
from explorer.core.errors import StudyError
from explorer.inputs.study.requirements import Requirement, study_requirements
from explorer.inputs.study.tests import resolve_tests
from explorer.inputs.study.tuning import parse_tuning
from explorer.physics.transient import StepTest, simulate
from explorer.pipeline.checks import checked_metric
from explorer.pipeline.tasks import bench_tests

PAPER_DESIGN = {"A_r0": "0.1 mm^2", "d": "1 mm", "bender": "CMBR08", "x0": "fail-safe"}  # the paper's own x0


def _step_verdicts(study, system, every_repeat: bool = True):
    """{requirement name: verdict} of every step requirement of ``study`` on ``system``, from
    fresh simulations of the study's step tests, each checked as the run checks it: against the
    worst repeat (explorer.pipeline.checks.checked_metric), the virgin step included; with
    ``every_repeat`` False against the last repeat (what a tuning with ``every_repeat = false``
    is scored on)."""
    tests = resolve_tests(study)
    reqs = study_requirements(study, tests)
    out, rises = {}, []
    for label, test in step_tests(bench_tests(tests)):
        m = simulate(system, test).metrics
        rises.append(m.get("rise_time_ms_worst", m["rise_time_ms"]))
        for r in reqs:
            if r.test == label:
                out[r.name] = r.verdict(m.get(checked_metric(r.metric, m) if every_repeat else r.metric))[0]
    return out, max(rises) if all(math.isfinite(x) for x in rises) else math.nan


@pytest.fixture(scope="module")
def paper_tuned(paper):
    # the gains-only tuning on the last repeat these tests were written for ([tuning] structures =
    # ["pid"], every_repeat = false); the structure search is tested in tests/analysis/
    gains_only = dataclasses.replace(paper.tuning, structures=("pid",), every_repeat=False)
    return explorer.tune(dataclasses.replace(paper, tuning=gains_only), PAPER_DESIGN)


@pytest.mark.slow
def test_paper_design_tuned_meets_the_default_requirements_and_beats_the_fixed_gains(paper, paper_tuned):
    fixed, auto = paper_tuned.iloc[0], paper_tuned.iloc[1]
    assert fixed["controller"] == "fixed" and fixed["K_p_V_per_mm"] == 9.0  # the paper's gains (Table 4)
    # on the last repeat, as this tuning is scored (on every repeat the virgin 0.3 mm step never
    # settles with these gains: docs/control.md, the dead band)
    verdicts, worst_auto = _step_verdicts(paper, paper_tuned.attrs["system"], every_repeat=False)
    assert verdicts and all(v == "met" for v in verdicts.values()), verdicts
    _, _, system = design_system(paper, PAPER_DESIGN)
    fixed_verdicts, worst_fixed = _step_verdicts(paper, system, every_repeat=False)
    assert any(v != "met" for v in fixed_verdicts.values())  # the paper's gains miss some
    # worst case over the steps and their repeats: the paper's virgin 0.3 mm step takes 10.9 ms
    assert worst_auto < worst_fixed
    assert auto["simulations"] <= 300


@pytest.mark.slow
def test_paper_design_tuned_clear_of_the_overshoot_bound(paper, paper_tuned):
    # the gains tuned before the margin (K_p = 12.9 V/mm, K_I = 782 V/(mm s), K_D = 0.0116
    # V s/mm, N = 4680 1/s, clamping) overshot the 0.5 mm step by 10.11 % against 10 %, and
    # 0.4 % on K_D flipped the verdict: tuned onto the bound
    res = paper_tuned.attrs["result"]
    assert res.margin == 0.1 and res.feasible and not res.missed
    # what the margin did not reach is said against the tightened bounds
    assert all("fails" in m for m in res.margin_missed) and res.margin_met == (not res.margin_missed)
    system = paper_tuned.attrs["system"]
    tests = step_tests(bench_tests(resolve_tests(paper)))
    for f in (1.0, 0.996, 1.004, 0.97, 1.03):  # the amplifier's K_D set to a few %
        sys_f = system.with_(controller__K_D=system.controller.K_D * f)
        for _label, test in tests:
            over = simulate(sys_f, test).metrics["overshoot_pct"]
            assert over <= (9.0 if f == 1.0 else 10.0), (f, _label, over)  # 10 % less the margin


def test_tuning_margin_tightens_each_bound_and_is_a_study_key():
    reqs = (
        Requirement("overshoot_pct", "0.5mm", max=10.0),
        Requirement("steady_state_error_um", "0.5mm", min=-10.0, max=10.0),
        Requirement("rise_time_ms", None, min=2.0, max=7.0),
    )
    t = tighten(reqs, 0.1)
    assert (t[0].max, t[1].min, t[1].max) == (9.0, -9.0, 9.0)
    assert t[2].min == pytest.approx(2.2) and t[2].max == pytest.approx(6.3)
    assert tighten(reqs, 0.0) == reqs
    assert parse_tuning({}, "s").margin == 0.1 and parse_tuning({"margin": 0}, "s").margin == 0.0
    for bad in (1, -0.1, "10 %", True):
        with pytest.raises(StudyError, match="margin"):
            parse_tuning({"margin": bad}, "s")
    with pytest.raises(ValueError, match="margin"):
        TuningSpec(margin=1.0)


def _step(rise_last, rise_first, sse_first=-40.0):
    rise_worst = math.nan if math.isnan(rise_first) or math.isnan(rise_last) else max(rise_first, rise_last)
    return {
        "rise_time_ms": rise_last,
        "rise_time_ms_first": rise_first,
        "rise_time_ms_worst": rise_worst,
        "overshoot_pct": 0.0,
        "steady_state_error_um": -1.0,
        "steady_state_error_um_first": sse_first,
        "steady_state_error_um_worst": sse_first,
    }


def test_a_set_point_never_reached_on_any_repeat_is_infeasible_whatever_the_last_repeat_says():
    # the small-d CMBR07 case: the virgin step never reaches its set point, the last one does
    # (the integrator and the hysteresis primed by the earlier repeats) within the bound
    tests = [("0.3mm", StepTest(step=0.3e-3))]
    reqs = (Requirement("rise_time_ms", "0.3mm", max=7.0), Requirement("overshoot_pct", "0.3mm", max=10.0))
    score, worst, missed = score_metrics({"0.3mm": _step(5.0, math.nan)}, tests, reqs)
    assert score >= 1000.0 and math.isnan(worst)
    # named by the repeat that misses: the plain name is the last repeat's, which is met
    assert missed == [
        "rise_time_ms_first_at_0.3mm = NaN (set point never reached on the first, virgin repeat)"
    ]
    # never reaching never pays: worse than the slowest finite rise within the 20 ms hold
    slow = score_metrics({"0.3mm": _step(19.9, 19.9)}, tests, reqs)[0]
    assert slow >= 1000.0 and score > slow
    # ... also without a rise-time requirement, and graded: nearer the set point scores better
    s_near = score_metrics({"0.3mm": _step(5.0, math.nan, -31.0)}, tests, reqs[1:])[0]
    s_far = score_metrics({"0.3mm": _step(5.0, math.nan, -200.0)}, tests, reqs[1:])[0]
    assert 1000.0 <= s_near < s_far
    # a middle repeat (first and last reach it) is named by the worst
    mid = dict(_step(5.0, 6.0), rise_time_ms_worst=math.nan)
    assert score_metrics({"0.3mm": mid}, tests, reqs)[2] == [
        "rise_time_ms_worst_at_0.3mm = NaN (set point never reached on a middle repeat)"
    ]


@pytest.mark.slow
def test_small_d_cmbr07_tuning_reaches_every_set_point_on_every_repeat_or_says_so(paper):
    """The optimiser's design of the paper study (7 mm spool, fail-safe x0): the tuned gains reach
    every set point on every repeat (the tuner's runs, and fresh simulations of the study's steps),
    yet the design cannot meet every default requirement (it ripples on its holds): the tuner says
    so, and each requirement it names fails again on the fresh simulations."""
    design = {"A_r0": "0.1137 mm^2", "d": "0.4506 mm", "bender": "CMBR07"}
    table = explorer.tune(paper, design)
    res = table.attrs["result"]
    assert res.n_simulations <= 300
    unreached = [
        (lab, sfx)
        for lab, m in res.metrics.items()
        for sfx in ("", "_first", "_worst")
        if not math.isfinite(m.get("rise_time_ms" + sfx, math.nan))
    ]
    assert unreached == []
    system = table.attrs["system"]
    for label, test in step_tests(bench_tests(resolve_tests(paper))):
        m = simulate(system, test).metrics
        assert all(math.isfinite(m["rise_time_ms" + sfx]) for sfx in ("", "_first", "_worst")), (label, m)
    assert res.feasible is False and res.missed
    verdicts, _ = _step_verdicts(paper, system)
    for item in res.missed:
        # the tuner names the repeat (rise_time_ms_worst_at_0.3mm); the requirement is checked on
        # every repeat under its plain name (the worst repeat, the virgin step included)
        name = re.sub(r"_(worst|first)_at_", "_at_", item.split(" = ")[0])
        assert verdicts[name] != "met", (item, verdicts)


@pytest.mark.slow
def test_large_spool_tuning_reaches_every_set_point_where_the_fixed_gains_do_not(large):
    row = explorer.run_study(large).ranked.iloc[0]
    design = {"A_r0": f"{float(row.A_r0_mm2)!r} mm^2", "d": f"{float(row.d_mm)!r} mm", "bender": row.bender}
    table = explorer.tune(large, design)
    tests = step_tests(bench_tests(resolve_tests(large)))
    _, _, system = design_system(large, design)

    def settled(sys_):
        return [simulate(sys_, t).metrics["settling_time_ms"] for _l, t in tests]

    fixed = settled(system)
    auto = settled(table.attrs["system"])
    # "reached": inside the +-2 % band of the set point before the end of the hold, and staying
    assert not all(math.isfinite(s) for s in fixed)
    assert all(math.isfinite(s) for s in auto), auto


@pytest.mark.slow
def test_tuning_is_deterministic_and_serial_equals_parallel(paper):
    _, _, system = design_system(paper, PAPER_DESIGN)
    tests = [("0.5mm", StepTest(step=0.5e-3, repeats=1))]
    spec = TuningSpec(max_simulations=24, scan=8, seed=7)
    a = tune_system(system, tests, study_requirements(paper), spec)
    b = tune_system(system, tests, study_requirements(paper), spec)
    with ProcessPoolExecutor(2) as pool:
        c = tune_system(system, tests, study_requirements(paper), spec, map_fn=pool.map)
    assert a.gains == b.gains == c.gains  # bit for bit
    assert a.score == b.score == c.score
    assert a.n_simulations <= 24
    assert not np.array_equal(
        scan_points(spec, a.start_gains),  # the seed is used
        scan_points(TuningSpec(scan=8, seed=8), a.start_gains),
    )
