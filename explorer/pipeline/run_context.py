"""What every stage of a run is given: the :class:`RunContext` (the study, its tests and the
requirements in force, the cache, where simulations run, the output directory, the timings), and
the typed results the stages hand each other (:mod:`explorer.pipeline.stages`)."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from explorer.inputs.study.execution import resolve_scheduler
from explorer.inputs.study.requirements import study_requirements
from explorer.inputs.study.tests import resolve_tests
from explorer.pipeline.cache import Cache
from explorer.pipeline.scheduling import Background
from explorer.pipeline.tasks import Task, check_study_grids

__all__ = [
    "RunContext",
    "open_context",
    "Survey",
    "Plan",
    "Optimum",
    "Confirmation",
    "Bands",
    "Answer",
]


@dataclass
class RunContext:
    """One run: its inputs, where it runs and what it has measured so far."""

    study: Any  # explorer.inputs.study.Study
    out: Path
    tests: Any  # the resolved [tests] (explorer.inputs.study.tests.TestsSpec)
    requirements: tuple  # the requirements in force (explorer.inputs.study.requirements.Requirement)
    cache: Cache
    backend: str  # "serial", "loky" or "dask"
    jobs: int
    scheduler: str | None  # a dask scheduler's address, or None
    progress: bool | None
    top_k: int  # the designs the full model confirms (the study's, or the caller's)
    min_parallel: int  # fewer simulations than this run here rather than in the pool
    stop: threading.Event = field(default_factory=threading.Event)  # set on Ctrl-C
    timings: dict[str, float] = field(default_factory=dict)  # stage -> wall seconds
    background: list[Background] = field(default_factory=list)  # waited for before the lock goes
    warm: Background | None = None  # the pool's warm-up, started while the sweep runs
    announce: Callable[[str], None] | None = None  # told each stage's line as the stage starts

    @contextmanager
    def timed(self, name: str):
        """Add the wall time of the block to ``timings[name]``."""
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.timings[name] = self.timings.get(name, 0.0) + time.perf_counter() - t0

    def say(self, line: str) -> None:
        """Announce a stage as it starts (the command line prints it at once, also when piped)."""
        if self.announce is not None:
            self.announce(line)

    def wait_for_pool(self) -> None:
        """Wait for the pool's warm-up, when one was started (an Event, never Thread.join)."""
        if self.warm is not None:
            self.warm.first()

    def cancel_background(self, timeout: float | None) -> None:
        """Stop the background work (it starts nothing more) and wait up to ``timeout`` s."""
        self.stop.set()
        for work in self.background:
            work.cancel(timeout=timeout)


def open_context(
    study, out_dir, *, backend, jobs, scheduler, confirm_top, progress, announce=None
) -> RunContext:
    """The context of a run of ``study`` into ``out_dir``; the study's tests, the requirements and
    the output grids are checked here, before any work."""
    ex = study.execution
    backend = backend or ex.backend
    tests = resolve_tests(study)  # the stroke check: before any work
    top_k = study.ranking.top_k if confirm_top is None else confirm_top
    if top_k > 0:  # output grids too coarse or too long: before any work
        check_study_grids(study, tests)
    out = Path(out_dir)
    return RunContext(
        study=study,
        out=out,
        tests=tests,
        requirements=study_requirements(study, tests),
        cache=Cache(out),
        backend=backend,
        jobs=jobs or ex.jobs,
        scheduler=resolve_scheduler(scheduler, ex, study.source) if backend == "dask" else None,
        progress=progress,
        top_k=top_k,
        min_parallel=ex.min_parallel,
        announce=announce,
    )


@dataclass
class Survey:
    """The sweep, ranked, with the robust stage's yields and candidates (None without tolerances)."""

    result: Any  # explorer.analysis.survey.study_survey.StudyResult
    robust: Any  # explorer.pipeline.robustness.RobustStage | None


@dataclass
class Plan:
    """The confirmation's simulations, each design with its own controller."""

    tasks: list[Task]
    tuned: dict[int, dict]  # rank -> tuning record (gains, mode, verdict)


@dataclass
class Optimum:
    """The optimiser's result (None without ``[optimise]``) and the optimum's own runs."""

    result: Any  # explorer.analysis.optimise.OptimiseResult | None
    tasks: list[Task]
    records: dict[str, dict]  # task key -> simulation record
    tuned: dict[int, dict]  # rank -> the optimum's tuning record


@dataclass
class Confirmation:
    """Every confirmed simulation and the tables made of them."""

    tasks: list[Task]
    results: dict[str, dict]  # task key -> simulation record
    confirmed: Any  # pandas DataFrame (confirmed.csv), or None when nothing was confirmed
    verdicts: Any  # pandas DataFrame (requirements.csv), or None


@dataclass
class Answer:
    """The search's answer (``record``: status, nearest miss, trade-offs, sentence) and what it
    was computed from, to name the run's recommended design in it."""

    search: Any  # explorer.analysis.search.SearchResult
    yield_model: Any  # explorer.analysis.search.YieldModel, or None without tolerances
    min_yield: float | None
    record: dict


@dataclass
class Bands:
    """The bands over the unknowns and the confirmation table with their columns."""

    confirmed: Any  # pandas DataFrame, or None
    bands: dict[int, Any]  # rank -> explorer.analysis.control.bands.BandResult
    files: dict[str, Path]
