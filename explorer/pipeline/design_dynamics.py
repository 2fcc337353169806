"""API: a design's own controller and the band of its dynamic predictions.

    >>> explorer.tune(study, {"A_r0": "0.1 mm^2", "d": "1 mm", "bender": "CMBR08"})
    >>> explorer.sensitivity(study, design, tune=False)

Both take the study's tests (``[tests]``), requirements in force (defaults included),
``[tuning]`` and ``[unknowns]``, and return pandas tables in display units.
"""

from __future__ import annotations

import dataclasses
import math

import pandas as pd

from explorer.analysis.control.bands import sensitivity_system
from explorer.analysis.control.tuning import (
    TuningSpec,
    evaluate_gains,
    score_metrics,
    step_tests,
    tune_system,
)
from explorer.analysis.designs.full_model import design_system
from explorer.inputs.study.requirements import study_requirements
from explorer.inputs.study.tests import resolve_tests
from explorer.pipeline.controllers import GAIN_COLUMNS, controller_kwargs
from explorer.pipeline.tasks import bench_tests

__all__ = ["tune", "sensitivity"]

#: step metrics shown per test in the table of :func:`tune`
TUNE_METRICS = (
    "rise_time_ms",
    "overshoot_pct",
    "settling_time_ms",
    "steady_state_error_um",
    "hold_ripple_um",
    "q_null_lpm",
)


def _row(
    controller: str, gains: dict, anti_windup: str, score: tuple, metrics: dict, n_sim: int, structure: str
) -> dict:
    worst, missed = score[1], score[2]
    row = {"controller": controller}
    for col, g, f in GAIN_COLUMNS:
        row[col] = gains[g] * f
    row.update(
        anti_windup=anti_windup,
        controller_structure=structure,
        meets_step_requirements=score[0] < 1000.0 and not missed,
        worst_rise_time_ms=worst,
        missed="; ".join(missed),
        simulations=n_sim,
    )
    for label, m in metrics.items():
        for k in TUNE_METRICS:
            row[f"{k}_at_{label}"] = m.get(k, math.nan)
    return row


def tune(study, design, *, seed: int | None = None, workers=map) -> pd.DataFrame:
    """Tune the PID of one design of ``study`` (``[tuning]`` settings; ``seed`` overrides its
    seed) on the study's step tests against its requirements, and compare with the study's
    own gains.

    Returns a table of two rows, ``controller`` = "fixed" (the study's ``[controller]``) and
    "auto" (the tuned one), with the gains (``K_p_V_per_mm``, ``K_I_V_per_mm_s``,
    ``K_D_V_s_per_mm``, ``filter_coefficient_per_s``), ``anti_windup``, ``controller_structure``,
    ``meets_step_requirements``, ``worst_rise_time_ms``, ``missed`` (the step requirements not
    met), ``simulations`` and ``<metric>_at_<test>`` of each step test. The full
    :class:`explorer.analysis.control.tuning.TuningResult` is in ``table.attrs["result"]``. ``workers``: a
    ``map`` for the scan's batch (a process pool's map gives the same gains).
    """
    _, _, system = design_system(study, design)
    tests = resolve_tests(study)
    reqs = study_requirements(study, tests)
    kw = study.tuning.spec_kwargs()
    if seed is not None:
        kw["seed"] = int(seed)
    spec = TuningSpec(**kw)
    steps = step_tests(bench_tests(tests))
    res = tune_system(system, steps, reqs, spec, map_fn=workers)
    # both rows on the tests the tuning used (its repeats), so that they compare like for like
    tuned_steps = step_tests(bench_tests(tests))
    if spec.repeats is not None:
        tuned_steps = [(lab, dataclasses.replace(t, repeats=spec.repeats)) for lab, t in tuned_steps]
    fixed_metrics = evaluate_gains(system, res.start_gains, tuned_steps)
    fixed = _row(
        "fixed",
        res.start_gains,
        res.start_anti_windup,
        score_metrics(fixed_metrics, tuned_steps, reqs, spec.every_repeat),
        fixed_metrics,
        len(tuned_steps),
        res.start_structure,
    )
    auto = _row(
        "auto",
        res.gains,
        res.anti_windup,
        (res.score, res.worst_rise_time_ms, res.missed),
        res.metrics,
        res.n_simulations,
        res.structure,
    )
    table = pd.DataFrame([fixed, auto])
    table.attrs["result"] = res
    table.attrs["system"] = system.with_(
        **controller_kwargs({"gains": res.gains, "anti_windup": res.anti_windup, "structure": res.structure})
    )
    return table


def sensitivity(
    study,
    design,
    *,
    tune: bool | None = None,
    samples: int | None = None,
    seed: int | None = None,
    map_fn=map,
) -> pd.DataFrame:
    """The band of every full-model metric of one design over the study's ``[unknowns]``.

    ``tune``: tune the controller first (:func:`tune`); None follows ``[tuning] mode``. With a
    tuned controller the derivative filter N is the tuning's, not an unknown. ``samples``,
    ``seed`` override ``[unknowns]``. Returns one row per test and metric: ``test``,
    ``metric``, ``nominal``, ``min``, ``max``, ``driver`` (the unknown most rank-correlated with
    the metric over the sample), ``rho`` (Spearman); ``table.attrs["result"]`` is the
    :class:`explorer.analysis.control.bands.BandResult` (with the step responses' envelopes).
    """
    spec = study.unknowns
    auto = study.tuning.auto if tune is None else bool(tune)
    if auto:
        system = _tuned_system(study, design)
    else:
        _, _, system = design_system(study, design)
    tests = bench_tests(resolve_tests(study))
    res = sensitivity_system(
        system,
        tests,
        spec.for_tuning(auto),
        spec.samples if samples is None else samples,
        spec.seed if seed is None else seed,
        map_fn=map_fn,
    )
    table = res.to_frame()
    table.attrs["result"] = res
    table.attrs["system"] = system
    return table


def _tuned_system(study, design):
    return tune(study, design).attrs["system"]
