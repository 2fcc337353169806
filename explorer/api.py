"""The Python API: every function the command line uses, under one name space.

Quantities passed to these functions are SI floats, or strings with a unit (``"0.1 mm^2"``);
tables come back in display units with the unit in each column name. The work is done below
(:mod:`explorer.analysis.designs.point`, :mod:`explorer.analysis.survey.study_survey`, :mod:`explorer.analysis.optimise`, :mod:`explorer.pipeline`); the heavy parts
(the full model, the optimiser, the batch job) load on first use, so importing this module
stays fast.
"""

from __future__ import annotations

import importlib

from explorer.analysis.designs import point as _designs
from explorer.analysis.designs.point import Design, design_record, make_design, resolve_x0
from explorer.analysis.survey.study_survey import StudyResult, rank_sweep, run_study
from explorer.core.errors import StudyError
from explorer.inputs.catalog import Catalog, load_catalog
from explorer.inputs.study import Study, default_study, load_study, study_schema
from explorer.physics.constraints import X0_RULES
from explorer.physics.params import Bender

__all__ = [
    "Design",
    "StudyResult",
    "evaluate",
    "make_design",
    "run_study",
    "rank_sweep",
    "resolve_x0",
    "design_record",
    "simulate",
    "compare",
    "evaluate_designs",
    "load_study",
    "default_study",
    "load_catalog",
    "study_schema",
    "Catalog",
    "Study",
]

#: names served on first use from the module that defines them (they import numba or cvxpy)
_LAZY = {
    "optimise": "explorer.analysis.optimise",
    "OptimiseResult": "explorer.analysis.optimise",
    "run_pipeline": "explorer.pipeline",
    "PipelineResult": "explorer.pipeline",
    "system_from_study": "explorer.physics.transient",
    "StepTest": "explorer.physics.transient",
    "SineTest": "explorer.physics.transient",
    "compare": "explorer.pipeline.side_by_side",
    "evaluate_designs": "explorer.analysis.designs.table",
    "design_system": "explorer.analysis.designs.full_model",
    "tune": "explorer.pipeline.design_dynamics",
    "sensitivity": "explorer.pipeline.design_dynamics",
    "calibrate": "explorer.analysis.calibration.fitting",
    "load_calibration": "explorer.inputs.calibration_file",
}


def __getattr__(name):
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _one_value(v) -> bool:
    """A single design quantity (a number, a unit string, a bender or None), not an array."""
    return v is None or isinstance(v, (str, int, float, Bender)) or (hasattr(v, "ndim") and v.ndim == 0)


#: the plausible range of a design quantity [display unit], as the command line's options hold
#: them (explorer.cli.options.QUANTITY_OPTIONS; a test keeps the two equal), and the factor beyond
#: it still accepted
DESIGN_RANGES = {
    "A_r0": ("mm^2", 1e-6, 1e-3, 10.0),
    "d": ("mm", 1e-3, 0.05, 10.0),
    "x0": ("mm", 1e-3, 1e-3, 1.0),
}
DESIGN_SLACK = 1e3


def _check_design_values(**values) -> None:
    """StudyError, as the command line's ``--Ar0/--d/--x0`` give, for a design quantity far
    outside its plausible range (``d = "1e-300 mm"``, ``A_r0 = "1e300 mm^2"``: NaN or null
    outputs). Values are SI numbers or unit strings; arrays are left to the table path."""
    from explorer.core.units import parse_quantity

    si = {"A_r0": "m^2", "d": "m", "x0": "m"}
    for name, v in values.items():
        if v is None or not isinstance(v, (str, int, float)) or isinstance(v, bool):
            continue
        if name == "x0" and v in X0_RULES:  # a rule ("fail-safe", "free", ...), not a quantity
            continue
        x = parse_quantity(v, si[name], name) if isinstance(v, str) else float(v)
        unit, factor, lo, hi = DESIGN_RANGES[name]
        shown = x / factor
        if name == "x0" and x == 0:
            continue
        if not lo / DESIGN_SLACK <= shown <= hi * DESIGN_SLACK:
            raise StudyError(
                f"{name} = {shown:.3g} {unit} is not a plausible {name}: expected about {lo:g}-{hi:g} {unit} "
                f"(a factor {DESIGN_SLACK:g} beyond is accepted)"
            )


def evaluate(study, designs=None, *, A_r0=None, d=None, bender=None, x0=None):
    """The simplified model's outputs and margins of one design (a dict) or of many (a DataFrame).

    One design: ``evaluate(study, A_r0="0.1 mm^2", d="1 mm", bender="CMBR08")`` returns the
    ``evaluate --json`` dict (display units). Many: arrays or lists for any of ``A_r0``, ``d``,
    ``bender``, ``x0`` (broadcast together; SI numbers or unit strings), or ``designs`` = a
    DataFrame (columns ``A_r0, d, bender[, x0, name]`` or the ranked table's ``A_r0_mm2, d_mm,
    x0_mm``), a list of dicts or of design strings (``"paper: A_r0=0.1 mm^2, d=1 mm,
    bender=CMBR08"``): a DataFrame, one row per design, the columns of ``ranked.csv``
    (:func:`explorer.analysis.designs.table.evaluate_designs`).
    """
    if designs is None and all(_one_value(v) for v in (A_r0, d, bender, x0)):
        _check_design_values(A_r0=A_r0, d=d, x0=x0)  # what `explorer evaluate` refuses
        return _designs.evaluate(study, A_r0=A_r0, d=d, bender=bender, x0=x0)
    table = importlib.import_module("explorer.analysis.designs.table")  # deferred: a table needs pandas
    return table.evaluate_designs(study, designs, A_r0=A_r0, d=d, bender=bender, x0=x0)


def _check_test_fits(study, test) -> None:
    """StudyError, as ``explorer simulate --step/--amplitude`` gives, for a step or a sine
    amplitude that is not > 0 and at most the study's stroke (the valve could never reach it)."""
    X_max = study.main_stage.max_stroke
    kind = getattr(test, "kind", None)
    what = {"step": ("step", "the step"), "sine": ("amplitude", "the sine amplitude")}.get(kind)
    if what is None:
        return
    v = float(getattr(test, what[0]))
    if not 0 < v <= X_max * (1 + 1e-12):
        raise StudyError(
            f"{type(test).__name__}({what[0]}={v * 1e3:g} mm): {what[1]} must be > 0 and at most "
            f"the stroke, {X_max * 1e3:g} mm"
        )


def simulate(study, design, test, **kw):
    """Run the full transient model on one design of ``study``.

    ``design`` is an :class:`explorer.Design` (or a dict of :func:`make_design` arguments:
    ``{"A_r0": "0.1 mm^2", "d": "1 mm", "bender": "CMBR08"}``); ``test`` a :class:`StepTest`,
    :class:`SineTest` or a callable demand. The upper stop of each piezo-valve is the design's
    x_max from the simplified model (eq 29). Returns a result with ``.metrics``, ``.success``,
    ``.message`` and ``.to_frame()``.
    """
    if isinstance(design, dict):  # what `explorer simulate --Ar0/--d/--x0` refuses
        _check_design_values(**{k: design.get(k) for k in ("A_r0", "d", "x0")})
    # deferred: the full model imports numba; `explorer evaluate` goes through this module too
    _, _, system = importlib.import_module("explorer.analysis.designs.full_model").design_system(
        study, design
    )
    _check_test_fits(study, test)  # what `explorer simulate` refuses, refused here too
    if hasattr(test, "duration"):  # a grid too coarse or too long for the test: StudyError, with what works
        sol = study.solver
        importlib.import_module("explorer.physics.transient.grid").check_output_grid(
            test, sol.output_step, study.main_stage.max_velocity, f"{study.source} {type(test).__name__}"
        )
    return importlib.import_module("explorer.physics.transient").simulate(system, test, **kw)
