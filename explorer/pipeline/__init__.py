"""The batch job, split by what each part does::

    tasks.py      one Task per (design, test), its content-hash key, code_version, the test objects
    cache.py      cache/<key>.json and histories/<key>.npz, written atomically; load_history
    executors.py  where simulations run (serial, loky, dask)
    progress.py   the progress bars on a terminal (tqdm): simulations, tuning, bands, datasheet
    checks.py     the [requirements] checks of one confirmed design
    confirmation.py  the confirmation table and the final ranking
    report.py     report.html of a run (explorer.plots.report_page)
    run.py        run_pipeline: sweep, rank, confirm, optimise, write every output

Every simulation is keyed by a content hash of all it depends on and stored the moment it
finishes, with atomic writes: a rerun recomputes nothing unchanged, a run killed at any point
resumes without redoing finished work. A simulation that fails marks its row; the batch goes on.
"""

from __future__ import annotations

import importlib

#: public name -> the module that defines it; imported on first access (PEP 562), so that a
#: worker process unpickling ``explorer.pipeline.executors._run_one`` imports the executors and
#: what they need, not the report, its plots and the optimiser (about 1 s of start-up per worker)
_WHERE = {
    "Execution": "explorer.inputs.study",
    "Requirement": "explorer.inputs.study",
    "Requirements": "explorer.inputs.study",
    "SINE_METRICS": "explorer.inputs.study",
    "STEP_METRICS": "explorer.inputs.study",
    "TestsSpec": "explorer.inputs.study",
    "parse_execution": "explorer.inputs.study",
    "parse_requirements": "explorer.inputs.study",
    "parse_tests": "explorer.inputs.study",
    "resolved_study_json": "explorer.inputs.study",
    "Cache": ".cache",
    "load_history": ".cache",
    "design_status": ".checks",
    "design_verdicts": ".checks",
    "failed_requirements": ".checks",
    "confirm": ".confirmation",
    "confirm_verdicts": ".confirmation",
    "final_ranking": ".confirmation",
    "Progress": ".progress",
    "run_tasks": ".executors",
    "runs_in_process": ".executors",
    "REPORT_POINTS": ".report.write",
    "REPORT_TRANSIENTS": ".report.write",
    "write_run_report": ".report.write",
    "PipelineResult": ".run",
    "run_pipeline": ".run",
    "OPTIMUM_RANK": ".tasks",
    "Task": ".tasks",
    "bench_tests": ".tasks",
    "build_tasks": ".tasks",
    "code_version": ".tasks",
    "design_tasks": ".tasks",
    "task_key": ".tasks",
}

__all__ = sorted(_WHERE)


def __getattr__(name: str):
    where = _WHERE.get(name)
    if where is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(where, __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_WHERE))
