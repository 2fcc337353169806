"""The batch job: sweep → rank → confirm the top designs with the full transient model.

``run_pipeline(study, out_dir)`` sweeps and ranks the study's design space, runs the study's
``[tests]`` on each of the ``top_k`` designs through :mod:`explorer.physics.transient`, checks the
metrics against ``[requirements]`` and writes ``ranked.csv`` (confirmed designs first),
``confirmed.csv``, ``study.json``, the time histories, the cache and ``report.html``.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from explorer.analysis.optimise import optimise
from explorer.analysis.survey.study_survey import run_study
from explorer.core.io import dumps, write_csv_atomic, write_text_atomic
from explorer.core.outdir import OutputLock
from explorer.inputs.study import resolved_study_json
from explorer.inputs.study.execution import resolve_scheduler
from explorer.inputs.study.requirements import study_requirements
from explorer.inputs.study.tests import resolve_tests
from explorer.pipeline.cache import Cache
from explorer.pipeline.confirmation import confirm, confirm_verdicts, final_ranking
from explorer.pipeline.controllers import band_simulations, band_stage, tuning_stage
from explorer.pipeline.datasheets import run_datasheets
from explorer.pipeline.executors import Background, prewarm, run_tasks, runs_in_process
from explorer.pipeline.memo import cached_optimise, cached_report
from explorer.pipeline.report.write import write_run_report
from explorer.pipeline.robust_stage import robust_stage
from explorer.pipeline.tasks import OPTIMUM_RANK, build_tasks, check_study_grids, code_version, design_tasks
from explorer.pipeline.thresholds import design_thresholds

__all__ = ["PipelineResult", "run_pipeline"]


@dataclass
class PipelineResult:
    study: Any
    study_result: Any
    ranked: Any
    confirmed: Any
    tasks: list = field(default_factory=list)
    results: dict = field(default_factory=dict)
    computed: int = 0
    optimum: Any = None  # explorer.analysis.optimise.OptimiseResult when the study has [optimise]
    out_dir: Path | None = None
    files: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)  # stage -> wall seconds
    requirements: tuple = ()  # the requirements in force (explorer.inputs.study.requirements.Requirement)
    recommendation: Any = (
        None  # the recommendation record (explorer.analysis.robust.recommendation.recommend)
    )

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
) -> PipelineResult:
    """Sweep, rank, confirm and write every output of ``study`` into ``out_dir``.

    The run holds ``out_dir``'s lock throughout (:class:`explorer.core.outdir.OutputLock`): a second
    run into the same directory stops with :class:`explorer.core.outdir.OutputBusy`; the leftover
    temporary files of an interrupted run are removed under the lock. A scheduler in the study
    file is used only when ``scheduler`` is ``"from-study"`` (dask runs pickled code).
    """
    threads: list = []  # background work of the run: waited for before the lock is released
    with OutputLock(out_dir, command=f"explorer run {study.source}") as lock:
        lock.remove_stale_temps(("cache", "histories"))
        try:
            return _run_pipeline(
                study,
                out_dir,
                backend=backend,
                jobs=jobs,
                scheduler=scheduler,
                confirm_top=confirm_top,
                progress=progress,
                report=report,
                threads=threads,
            )
        except KeyboardInterrupt:
            # Ctrl-C: the background starts no further batch of simulations and ends with the one
            # in flight (up to STOP_CHUNK runs: a second or two on the paper study); after 30 s the
            # run stops anyway: what the batch still stores are finished, atomically written,
            # content-keyed cache records
            for thread in threads:
                thread.cancel(timeout=30.0)
            raise
        except BaseException:
            for thread in threads:  # after an error: stop the background, then no write into out_dir
                thread.cancel(timeout=None)  # once the lock is gone (the batch in flight ends first)
            raise


def _run_pipeline(
    study, out_dir, *, backend, jobs, scheduler, confirm_top, progress, report, threads
) -> PipelineResult:
    out = Path(out_dir)
    ex = study.execution
    backend = backend or ex.backend
    jobs = jobs or ex.jobs
    scheduler = resolve_scheduler(scheduler, ex, study.source) if backend == "dask" else None
    tests = resolve_tests(study)  # the stroke check: before any work
    requirements = study_requirements(study, tests)
    timings: dict = {}
    t0 = time.perf_counter()
    k = study.ranking.top_k if confirm_top is None else confirm_top
    if k > 0:  # output grids too coarse or too long: before any work
        check_study_grids(study, tests)
    # the simulations a fresh run will ask for: the confirmation's and, with [unknowns], each design's
    # band (samples x tests more: hundreds, always worth the pool). When they call for the pool it is
    # started now, while the sweep runs, and the confirmation runs in it too, beside the optimiser
    expected = k * len(tests.labels)
    if study.unknowns.enabled:
        expected *= 1 + study.unknowns.samples
    fresh = not any((out / "cache").glob("*.json"))
    warm = prewarm(backend, jobs) if fresh and expected >= ex.min_parallel and expected > 0 else None
    min_parallel = 0 if warm is not None else ex.min_parallel
    sr = run_study(study)
    robust = robust_stage(study, sr, requirements, k)  # yields, distinct candidates, references
    ranked = sr.ranked
    tasks = (
        build_tasks(study, robust.task_rows if robust else ranked, tests, k) if k > 0 and len(ranked) else []
    )
    if robust is not None and k > 0:
        tasks += robust.reference_tasks(study, tests)
        timings.update(robust.timings)
    cache = Cache(out)
    # each design's own controller ([tuning] mode = "auto"), tuned before its tests run
    tasks, tuned = tuning_stage(
        study, tasks, tests, requirements, cache, backend=backend, jobs=jobs, timings=timings, warm=warm
    )
    pending = sum(1 for key in {t.key for t in tasks} if not cache.has(key))

    timings["sweep_rank_s"] = time.perf_counter() - t0

    stop = threading.Event()  # set on Ctrl-C: background work starts no further simulation

    def simulations():
        if warm is not None:
            warm.join()
        t = time.perf_counter()
        try:
            return run_tasks(
                tasks,
                cache,
                backend=backend,
                jobs=jobs,
                scheduler=scheduler,
                progress=progress,
                min_parallel=min_parallel,
                stop=stop,
            )
        finally:
            timings["simulations_s"] = time.perf_counter() - t

    def optimiser():
        t = time.perf_counter()
        try:
            return cached_optimise(study, out / "cache", optimise)  # by content hash (memo.py)
        finally:
            timings["optimise_s"] = time.perf_counter() - t

    # with the pool started for the bands, the pool runs the confirmation and then, at once, the
    # bands of the designs known now (sweep and references), while this process runs the
    # optimiser, the optimum's own runs and band, the thresholds and the datasheet: no core idles
    early = warm is not None and study.unknowns.enabled and backend == "loky" and jobs > 1 and bool(tasks)
    background = None
    opt = None
    opt_tasks: list = []
    if early:
        first_tasks, first_tuned = list(tasks), dict(tuned)
        background = Background(
            simulations,
            lambda: band_simulations(
                study, first_tasks, tests, cache, first_tuned, backend=backend, jobs=jobs, stop=stop
            ),
            stop=stop,
        )
        threads.append(background.start())
        if study.optimise is not None:
            opt = optimiser()
            sr.extras["pareto"] = opt.pareto
        results = background.first()
    elif study.optimise is not None:
        if not pending or runs_in_process(backend, jobs, pending, min_parallel):
            results = simulations()
            opt = optimiser()
        else:
            # the simulations run in worker processes; the optimiser runs here meanwhile
            sims = Background(simulations, stop=stop)
            threads.append(sims.start())
            opt = optimiser()
            results = sims.first()
        sr.extras["pareto"] = opt.pareto
    else:
        results = simulations()
    if opt is not None and opt.feasible and k > 0:
        # the exact optimum through the full model too (a handful of runs, after the optimiser)
        opt_tasks = design_tasks(study, OPTIMUM_RANK, opt.optimum, tests, code_version())
        opt_tasks, tuned = tuning_stage(
            study,
            opt_tasks,
            tests,
            requirements,
            cache,
            backend="serial",
            jobs=1,
            timings=timings,
            tuned=tuned,
        )
        results.update(run_tasks(opt_tasks, cache, backend="serial", progress=progress))
        tasks = tasks + opt_tasks
    optimum = opt.optimum if opt is not None else None
    confirmed = verdicts = sheets = None

    def datasheets(ds_backend, ds_jobs):
        t = time.perf_counter()
        try:
            return run_datasheets(
                study,
                None,
                confirmed,
                out,
                backend=ds_backend,
                jobs=ds_jobs,
                scheduler=scheduler,
                progress=progress,
                tasks=tasks,
            )
        finally:
            timings["datasheet_s"] = time.perf_counter() - t

    if tasks:
        t = time.perf_counter()
        thresholds = design_thresholds(tasks, cache, code_version(), tests.step_hold)
        timings["threshold_s"] = time.perf_counter() - t
        lookup = robust.lookup(ranked) if robust is not None else ranked  # reference designs: negative ranks
        confirmed = confirm(lookup, results, tasks, requirements, optimum=optimum, thresholds=thresholds)
        verdicts = confirm_verdicts(lookup, results, tasks, requirements, optimum=optimum)
        if robust is not None:
            confirmed = robust.label(confirmed)
        known = None  # band runs made beside this process, when the pool runs them
        here: list = opt_tasks  # band runs made in this process (the early path: the optimum's)
        if (
            background is None
            and study.datasheet is not None
            and study.unknowns.enabled
            and backend == "loky"
            and jobs > 1
        ):
            # not the early path (e.g. a rerun into a partly filled cache): the pool starts the bands now
            background = Background(
                lambda: None,
                lambda: band_simulations(
                    study, tasks, tests, cache, tuned, backend=backend, jobs=jobs, stop=stop
                ),
                stop=stop,
            )
            threads.append(background.start())
            here = []
        if background is not None:
            # the pool is busy with the bands; the datasheet of the design already recommended
            # (robust.label above) and the band runs left to this process run here meanwhile
            t = time.perf_counter()
            if study.datasheet is not None:
                sheets = datasheets("serial", 1)
            known = band_simulations(study, here, tests, cache, tuned, backend="serial", jobs=1)
            known.update(background.second())
            timings["bands_early_s"] = time.perf_counter() - t
        # tuned gains, metric bands over the unknowns, robust verdicts; bands.csv
        confirmed, band_files = band_stage(
            study,
            sr,
            confirmed,
            tasks,
            results,
            tests,
            requirements,
            cache,
            tuned,
            backend=backend,
            jobs=jobs,
            timings=timings,
            out_dir=out,
            known=known,
        )
    final = final_ranking(ranked, confirmed)
    files = {"ranked": out / "ranked.csv", "study": out / "study.json"}
    if confirmed is not None:
        files.update(band_files)
    write_csv_atomic(files["ranked"], final)
    if confirmed is not None:
        files["confirmed"] = out / "confirmed.csv"
        write_csv_atomic(files["confirmed"], confirmed)
        files["requirements"] = out / "requirements.csv"
        write_csv_atomic(files["requirements"], verdicts)
    write_text_atomic(files["study"], resolved_study_json(study, requirements))
    if opt is not None:
        files["pareto"] = out / "pareto.csv"
        files["optimum"] = out / "optimum.json"
        write_csv_atomic(files["pareto"], opt.pareto)
        write_text_atomic(files["optimum"], dumps(opt.to_json_dict()["optimum"]) + "\n")
    if study.datasheet is not None:  # the recommended (or every confirmed) design's datasheet
        files.update(sheets if sheets is not None else datasheets(backend, jobs))
    if robust is not None:  # one design to build, and why (recommendation.json)
        files.update(robust.write(out, confirmed, requirements))
    res = PipelineResult(
        study,
        sr,
        final,
        confirmed,
        tasks,
        results,
        cache.puts,
        opt,
        out,
        files,
        timings,
        requirements,
        robust.recommendation if robust is not None else None,
    )
    if report:
        t = time.perf_counter()
        res.files.update(cached_report(res, write_run_report))  # by content hash (memo.py)
        timings["report_s"] = time.perf_counter() - t
    timings["total_s"] = time.perf_counter() - t0
    return res
