"""The datasheet's hysteresis and threshold come from a flow-curve sweep slow enough that halving
its rate changes both by less than 10 %, the sweep period stated, with the spec's fast sweep
kept beside it. The bench is fed, in place of simulations, a spool that follows the command with
a backlash of 2 % of the stroke (rate-independent) behind a delay of 1 ms (a following lag whose
hysteresis halves with the rate): hysteresis 4 % + 400 tau/T %, which falls by less than 10 % on
a halving first from 0.8 s to 1.6 s when the spec's sweep is 0.2 s."""

import math
from pathlib import Path

import numpy as np
import pytest

from explorer.analysis.bench.testbench import DatasheetSpec, build_datasheet, slow_sweep_job, with_spec
from explorer.analysis.designs.full_model import design_system
from explorer.inputs.study import load_study
from explorer.physics.transient.flowcurve import flow_curve

ROOT = Path(__file__).resolve().parents[2]
TAU = 1e-3  # s
BACKLASH = 0.02  # of the stroke


def _runner(stroke, tau=TAU):
    def run(jobs):
        out = {}
        for j in jobs:
            if j.kind not in ("flow", "flow_slow"):
                out[j.label] = {"success": False, "message": "not simulated in this test", "metrics": {}}
                continue
            test = j.test
            t = np.linspace(0.0, test.times[-1], 40001)
            ref = np.interp(t, test.times, test.positions)
            delayed = np.interp(t - tau, test.times, test.positions)
            x = np.empty_like(t)
            y, b = 0.0, BACKLASH * stroke
            for i, c in enumerate(delayed):  # the play operator: backlash of half-width b
                y = min(max(y, c - b), c + b)
                x[i] = y
            out[j.label] = {"success": True, "metrics": {}, "history": {"t": t, "X_ref": ref, "X": x}}
        return out

    return run


@pytest.fixture(scope="module")
def bench():
    study = load_study(ROOT / "studies" / "paper.toml")
    system = design_system(study, {"A_r0": 1e-7, "d": 1e-3, "bender": "CMBR08", "x0": "fail-safe"})[2]
    spec = with_spec(DatasheetSpec(), sweep_time_s=0.2, n_frequencies=3, refine=0)
    runner = _runner(system.main_stage.max_stroke)
    return system, build_datasheet(system, spec, runner, name="backlash"), runner


def _figures(system, runner, T):
    job = slow_sweep_job(system, T)
    h = runner([job])[job.label]["history"]
    fc = flow_curve(h["t"], h["X_ref"], h["X"], system, job.test)
    return fc.hysteresis_pct, fc.threshold_pct


@pytest.mark.slow
def test_hysteresis_is_taken_where_halving_the_rate_no_longer_matters(bench):
    system, ds, runner = bench
    s = ds.summary
    T = s["hysteresis_sweep_time_s"]
    assert s["hysteresis_converged"]
    # each figure at T and at T/2 (independently run): within 10 %; at T/2 and T/4: not
    h1, t1 = _figures(system, runner, T)
    h2, t2 = _figures(system, runner, T / 2)
    h4, t4 = _figures(system, runner, T / 4)
    assert max(abs(h2 - h1) / h1, abs(t2 - t1) / t1) < 0.10
    assert max(abs(h4 - h2) / h2, abs(t4 - t2) / t2) >= 0.10
    assert s["hysteresis_pct"] == pytest.approx(h1)
    # the backlash's own hysteresis (4 %) plus the delay's 400 tau / T %
    assert s["hysteresis_pct"] == pytest.approx(4.0 + 400 * TAU / T, abs=0.3)
    # the fast sweep stays beside it, named as such, with the slow sweep's period stated
    assert s["hysteresis_fast_sweep_pct"] > s["hysteresis_pct"] * 1.2
    figs = list(ds.headline["figure"])
    assert any(f.startswith(f"hysteresis (slow sweep of {T:g} s") for f in figs), figs
    assert any(f.startswith("hysteresis at the fast sweep of 0.2 s") for f in figs), figs
    assert math.isfinite(s["hysteresis_halving_change_pct"])


def test_slow_sweeps_ahead_change_nothing_and_unasked_ones_run_only_when_ahead():
    """On a pool the slower sweeps go with the first round (``sweeps_ahead``), slowest first,
    since each is one long simulation; the sheet takes only those the halving rule asks for.
    With no delay the backlash's hysteresis does not depend on the rate: the first halving
    (0.2 s -> 0.4 s) changes nothing, so the 0.4 s sweep counts, not the 1.6 s one that also
    ran ahead. Without ``sweeps_ahead`` (serially) each slower sweep runs once the rule asks for
    it, and the 0.8 s and 1.6 s sweeps never run. Both give the same sheet."""
    import json

    study = load_study(ROOT / "studies" / "paper.toml")
    system = design_system(study, {"A_r0": 1e-7, "d": 1e-3, "bender": "CMBR08", "x0": "fail-safe"})[2]
    spec = with_spec(DatasheetSpec(), sweep_time_s=0.2, n_frequencies=3, refine=0)
    inner = _runner(system.main_stage.max_stroke, tau=0.0)
    sheets, calls = {}, {}
    for ahead in (True, False):
        calls[ahead] = []

        def run(jobs, log=calls[ahead]):
            log.append([j.label for j in jobs])
            return inner(jobs)

        sheets[ahead] = build_datasheet(system, spec, run, name="backlash, no delay", sweeps_ahead=ahead)
    first, *later = calls[True]
    slow = [j for j in first if j.startswith("flow|")]
    assert slow == ["flow|1.6", "flow|0.8", "flow|0.4"] and first[:3] == slow
    assert all(not j.startswith("flow|") for c in later for j in c)  # none run twice or later
    run_one_by_one = [j for c in calls[False] for j in c if j.startswith("flow|")]
    assert run_one_by_one == ["flow|0.4"]
    for ds in sheets.values():
        s = ds.summary
        assert s["hysteresis_converged"] and s["hysteresis_sweep_time_s"] == pytest.approx(0.4)
        assert s["hysteresis_pct"] == pytest.approx(_figures(system, inner, 0.4)[0])
    assert json.dumps(sheets[True].summary, default=str) == json.dumps(sheets[False].summary, default=str)
    assert sheets[True].n_simulations == sheets[False].n_simulations
