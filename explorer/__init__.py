"""Piezo pilot-stage design explorer: size the pilot stage of a two-stage servovalve driven by
piezoelectric ring benders (Tamburrano et al., Energies 2020, 13, 2267).

Python API::

    import explorer
    study = explorer.load_study("studies/paper.toml")
    result = explorer.run_study(study)       # result.ranked: pandas, best first
    explorer.evaluate(study, A_r0="0.1 mm^2", d="1 mm", bender="CMBR08")

The names below load on first use (``import explorer`` imports no numba, cvxpy, plotly or dask).
"""

from __future__ import annotations

import importlib

from explorer.core import numba_env as _numba_env  # noqa: F401  first: numba's cache directory is set before numba loads
from explorer.core.version import __version__

#: public name -> the module that defines it
_EXPORTS = {
    "Design": "explorer.api",
    "StudyResult": "explorer.api",
    "evaluate": "explorer.api",
    "make_design": "explorer.api",
    "run_study": "explorer.api",
    "simulate": "explorer.api",
    "compare": "explorer.api",
    "tune": "explorer.pipeline.design_dynamics",
    "sensitivity": "explorer.pipeline.design_dynamics",
    "Catalog": "explorer.inputs.catalog",
    "load_catalog": "explorer.inputs.catalog",
    "CatalogError": "explorer.core.errors",
    "ExplorerError": "explorer.core.errors",
    "StudyError": "explorer.core.errors",
    "UnitError": "explorer.core.errors",
    "Bender": "explorer.physics.params",
    "MainStage": "explorer.physics.params",
    "Oil": "explorer.physics.params",
    "OperatingPoint": "explorer.physics.params",
    "OptimiseResult": "explorer.analysis.optimise",
    "optimise": "explorer.analysis.optimise",
    "OptimiseSpec": "explorer.inputs.study",
    "run_pipeline": "explorer.pipeline",
    "Study": "explorer.inputs.study",
    "default_study": "explorer.inputs.study",
    "load_study": "explorer.inputs.study",
    "study_schema": "explorer.inputs.study",
    "SineTest": "explorer.physics.transient",
    "StepTest": "explorer.physics.transient",
    "system_from_study": "explorer.physics.transient",
    "frequency_response": "explorer.analysis.bench.testbench",
    "datasheet": "explorer.analysis.bench.testbench",
    "yield_": "explorer.analysis.robust.selection",
    "optimise_robust": "explorer.analysis.optimise.backoff",
    "calibrate": "explorer.analysis.calibration.fitting",
    "load_calibration": "explorer.inputs.calibration_file",
}

__all__ = [*_EXPORTS, "__version__"]


def __getattr__(name):
    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'explorer' has no attribute {name!r}")


def __dir__():
    return sorted([*globals(), *_EXPORTS])
