"""The simulations of a run: one :class:`Task` per (design, test), keyed by a content hash of all
it depends on (design, test, every model parameter, the code of the model).
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import time
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from explorer.core.sources import source_hash
from explorer.core.units import DISPLAY_FACTOR as F
from explorer.core.version import __version__
from explorer.inputs.study import TestsSpec
from explorer.inputs.study.tests import label_freq, label_length
from explorer.physics.transient import SineTest, StepTest, simulate, system_from_study
from explorer.physics.transient.grid import check_output_grid

__all__ = [
    "Task",
    "task_key",
    "bench_tests",
    "design_tasks",
    "build_tasks",
    "code_version",
    "simulate_task",
    "OPTIMUM_RANK",
    "check_study_grids",
]


def bench_tests(spec: TestsSpec) -> list[tuple[str, Any]]:
    """(label, test object) pairs of a ``[tests]`` section, steps first: ``("1mm", StepTest)``,
    ``("50Hz", SineTest)``."""
    out = [
        (
            label_length(s),
            StepTest(step=s, hold_time=spec.step_hold, zero_time=spec.step_zero, repeats=spec.step_repeats),
        )
        for s in spec.steps
    ]
    out += [
        (
            label_freq(f),
            SineTest(
                frequency=f,
                amplitude=spec.sine_amplitude,
                cycles=spec.sine_cycles,
                settling_cycles=spec.sine_settling_cycles,
            ),
        )
        for f in spec.sines
    ]
    return out


def check_study_grids(study, spec: TestsSpec) -> None:
    """Every test of ``spec`` against the study's output grid (:func:`explorer.physics.transient.grid.check_output_grid`):
    a StudyError naming the file, the test and the output_step that would work."""
    sol = study.solver
    for label, test in bench_tests(spec):
        check_output_grid(
            test, sol.output_step, study.main_stage.max_velocity, f"{study.source} [tests] {label}"
        )


@lru_cache(maxsize=1)
def code_version() -> str:
    """Hash of the full model's source code (and the package version): part of every cache key."""
    return source_hash("explorer.physics.params", "explorer.physics.transient", seed=__version__)


def _jsonable(obj):
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: _jsonable(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        return repr(float(obj))
    if isinstance(obj, (np.integer,)):
        return int(obj)
    return obj


@dataclass(frozen=True)
class Task:
    """One simulation: a design (rank in the ranked table) and one test."""

    key: str
    rank: int
    label: str
    system: Any
    test: Any


def task_key(system, test, version: str) -> str:
    payload = {"system": _jsonable(system), "test": _jsonable(test), "kind": test.kind, "code": version}
    text = json.dumps(payload, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:32]


def design_tasks(study, rank: int, row, tests: TestsSpec, version: str) -> list[Task]:
    """Every test of one design; ``row`` has the design-table columns (A_r0_mm2, d_mm, bender,
    x0_mm, x_max_mm)."""
    system = system_from_study(
        study,
        A_r0=row["A_r0_mm2"] / F["mm2"],
        d=row["d_mm"] / F["mm"],
        bender=study.catalog[row["bender"]],
        x0=row["x0_mm"] / F["mm"],
        x_max=row["x_max_mm"] / F["mm"],
    )
    return [
        Task(task_key(system, test, version), rank, label, system, test) for label, test in bench_tests(tests)
    ]


def build_tasks(study, ranked, tests: TestsSpec, k: int | None = None) -> list[Task]:
    """Tasks for the best ``k`` (default top_k) rows of ``ranked``, each with every test."""
    k = study.ranking.top_k if k is None else k
    version = code_version()
    return [
        t
        for _, row in ranked.head(k).iterrows()
        for t in design_tasks(study, int(row["rank"]), row, tests, version)
    ]


#: rank of the optimiser's optimum among the confirmed designs (the sweep's ranks start at 1)
OPTIMUM_RANK = 0


def simulate_task(system, test) -> dict:
    """Run one simulation: a run the solver cannot finish is a record with success False."""
    t0 = time.perf_counter()
    # a run the solver cannot finish comes back as a failed result (simulate marks it); any
    # exception here is a bug, reported and never cached as a result
    res = simulate(system, test)
    rec = {
        "success": bool(res.success),
        "message": str(res.message),
        "metrics": {
            k: (float(v) if isinstance(v, (int, float, np.floating, np.integer)) else v)
            for k, v in res.metrics.items()
        },
        "stats": {
            k: (float(v) if isinstance(v, (np.floating, np.integer)) else v) for k, v in res.stats.items()
        },
        "history": _history_bytes(res) if res.success else None,
    }
    rec["wall_s"] = time.perf_counter() - t0
    return rec


def _history_bytes(res) -> bytes:
    """The time history as ``.npz`` bytes (one exact float64 array per unit-suffixed column),
    made where the simulation ran. Binary, because formatting a CSV of a history costs ten
    times the simulation itself."""
    frame = res.to_frame()
    buf = io.BytesIO()
    np.savez(buf, **{c: np.ascontiguousarray(frame[c].to_numpy()) for c in frame.columns})
    return buf.getvalue()
