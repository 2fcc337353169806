"""The batch job: sweep → rank → confirm the top designs with the full transient model.

``run_pipeline(study, out_dir)`` sweeps and ranks the study's design space, runs the study's
``[tests]`` on each of the ``top_k`` designs through :mod:`explorer.physics.transient`, checks the
metrics against ``[requirements]`` and writes ``ranked.csv`` (confirmed designs first),
``confirmed.csv``, ``study.json``, the time histories, the cache and ``report.html``. The run is
the list of stages in :func:`_run` (:mod:`explorer.pipeline.stages`), each a function of the
:class:`~explorer.pipeline.run_context.RunContext` returning a typed result.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from explorer.core.outdir import OutputLock
from explorer.pipeline.executors import run_session
from explorer.pipeline.memo import cached_report
from explorer.pipeline.report.write import write_run_report
from explorer.pipeline.run_context import RunContext, open_context
from explorer.pipeline.stages import (
    answer_stage,
    bands_stage,
    confirmation_stage,
    datasheet_stage,
    optimum_stage,
    plan_stage,
    pool_stage,
    search_stage,
    start_pool,
    survey_stage,
    write_stage,
)
from explorer.pipeline.tasks import Task

__all__ = ["PipelineResult", "run_pipeline"]


@dataclass
class PipelineResult:
    """Everything a run made: the tables (display units), the records and the files written."""

    study: Any  # explorer.inputs.study.Study
    study_result: Any  # explorer.analysis.survey.study_survey.StudyResult (the sweep, ranked)
    ranked: Any  # pandas DataFrame: ranked.csv
    confirmed: Any  # pandas DataFrame: confirmed.csv (None when nothing was confirmed)
    tasks: list[Task] = field(default_factory=list)
    results: dict[str, dict] = field(default_factory=dict)  # task key -> simulation record
    computed: int = 0  # simulations run by this call (the rest came from the cache)
    optimum: Any = None  # explorer.analysis.optimise.OptimiseResult when the study has [optimise]
    out_dir: Path | None = None
    files: dict[str, Path] = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)  # stage -> wall seconds
    requirements: tuple = ()  # the requirements in force (explorer.inputs.study.requirements.Requirement)
    recommendation: dict | None = None  # recommendation.json (explorer.analysis.robust.recommendation)
    robust: Any = None  # explorer.pipeline.robustness.RobustStage (yields, candidates, references)
    bands: dict[int, Any] = field(default_factory=dict)  # rank -> BandResult over the unknowns
    tuned: dict[int, dict] = field(default_factory=dict)  # rank -> tuning record
    search: Any = None  # explorer.analysis.search.SearchResult with [search]
    answer: dict | None = None  # explorer.analysis.search.tradeoffs: status, nearest miss, trade-offs

    @property
    def n_failures(self) -> int:
        return sum(1 for t in self.tasks if not (self.results.get(t.key) or {}).get("success"))


def run_pipeline(
    study,
    out_dir,
    *,
    backend: str | None = None,
    jobs: int | None = None,
    scheduler: str | None = None,
    confirm_top: int | None = None,
    progress: bool | None = None,
    report: bool = True,
    announce=None,
) -> PipelineResult:
    """Sweep, rank, confirm and write every output of ``study`` into ``out_dir``.

    The run holds ``out_dir``'s lock throughout (:class:`explorer.core.outdir.OutputLock`): a second
    run into the same directory stops with :class:`explorer.core.outdir.OutputBusy`; the leftover
    temporary files of an interrupted run are removed under the lock. A scheduler in the study
    file is used only when ``scheduler`` is ``"from-study"`` (dask runs pickled code).
    ``announce``: a callable given one line as each stage starts ("sweep 8 676 designs ...").
    """
    with OutputLock(out_dir, command=f"explorer run {study.source}") as lock:
        lock.remove_stale_temps(("cache", "histories"))
        ctx = open_context(
            study,
            out_dir,
            backend=backend,
            jobs=jobs,
            scheduler=scheduler,
            confirm_top=confirm_top,
            progress=progress,
            announce=announce,
        )
        # on dask one client for the run, closed after the background ends
        with run_session(ctx.backend, ctx.jobs, ctx.scheduler):
            try:
                return _run(ctx, report=report)
            except KeyboardInterrupt:
                # Ctrl-C: the background starts no further batch of simulations and ends with the one
                # in flight (up to STOP_CHUNK runs: a second or two); after 30 s the run stops anyway:
                # what the batch still stores are finished, atomically written, content-keyed records
                ctx.cancel_background(timeout=30.0)
                raise
            except BaseException:
                # after an error: no write into out_dir once the lock is gone
                ctx.cancel_background(timeout=None)
                raise


def _run(ctx: RunContext, *, report: bool) -> PipelineResult:
    """The stages of a run, in order."""
    t0 = time.perf_counter()
    start_pool(ctx)  # the pool's workers start while the sweep runs
    survey = survey_stage(ctx)  # sweep, rank; yields, candidates, references
    if ctx.study.search.enabled and ctx.top_k > 0:
        plan, search = search_stage(ctx, survey)  # rounds until top_k designs meet every requirement
    else:
        plan, search = plan_stage(ctx, survey), None  # the top_k distinct designs, each tuned
    answer = answer_stage(ctx, survey, search)  # meets, or the nearest miss and the trade-offs
    pool = pool_stage(ctx, plan)  # the confirmation, then its bands: in the pool beside this process
    optimum = optimum_stage(ctx)  # the exact optimum and its own runs, here
    confirmation = confirmation_stage(
        ctx, survey, plan, optimum, pool, answer
    )  # the verdicts, the recommendation
    sheets = datasheet_stage(ctx, confirmation, pool)  # the recommended design's datasheet
    bands = bands_stage(ctx, plan, optimum, confirmation, pool)  # the bands over the unknowns
    final, files = write_stage(ctx, survey, optimum, confirmation, bands, sheets, answer)
    robust = survey.robust
    res = PipelineResult(
        study=ctx.study,
        study_result=survey.result,
        ranked=final,
        confirmed=bands.confirmed,
        tasks=confirmation.tasks,
        results=confirmation.results,
        computed=ctx.cache.puts,
        optimum=optimum.result,
        out_dir=ctx.out,
        files=files,
        timings=ctx.timings,
        requirements=ctx.requirements,
        recommendation=robust.recommendation if robust is not None else None,
        robust=robust,
        bands=bands.bands,
        tuned={**plan.tuned, **optimum.tuned},
        search=search,
        answer=answer.record if answer is not None else None,
    )
    if report:
        ctx.say("report ...")
        with ctx.timed("report_s"):
            res.files.update(cached_report(res, write_run_report))  # by content hash (memo.py)
    ctx.timings["total_s"] = time.perf_counter() - t0
    return res
