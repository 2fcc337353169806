"""The stages of a run, in the order :func:`explorer.pipeline.run.run_pipeline` calls them.

Each stage is a function of the :class:`~explorer.pipeline.run_context.RunContext` and of the typed
results of the stages before it, and returns its own. Where the simulations run is decided in one
place (:func:`pool_stage`, after :mod:`explorer.pipeline.scheduling`): the confirmation and the
bands of its designs go to the pool, in the background, when the run has one; everything else
runs here, serially while the background holds the pool.
"""

from __future__ import annotations

import zipfile
from contextlib import ExitStack
from dataclasses import dataclass
from functools import partial

from explorer.analysis.designs.drive_remnant import (
    NULL_STATE_COLUMNS,
    NULL_WINDOW_S,
    drive_columns,
    null_window_state,
)
from explorer.analysis.optimise import optimise
from explorer.analysis.search import YieldModel, answer, attach_answer, outcome_from_runs, run_search
from explorer.analysis.survey.study_survey import run_study
from explorer.core.io import dumps, write_csv_atomic, write_text_atomic
from explorer.inputs.study import resolved_study_json
from explorer.pipeline.cache import load_history
from explorer.pipeline.confirmation import confirm, confirm_verdicts, final_ranking
from explorer.pipeline.controllers import (
    StreamedRound,
    add_band_columns,
    add_tuning_columns,
    band_results,
    band_simulations,
    bands_table,
    robust_verdicts,
    stream_round,
    tune_tasks,
)
from explorer.pipeline.datasheets import run_datasheets
from explorer.pipeline.executors import (
    DASK_STREAM_CHUNK,
    NoExecutor,
    dask_executor,
    loky_executor,
    pool_map,
    prewarm,
    run_tasks,
)
from explorer.pipeline.memo import cached_optimise, surrogate_memo
from explorer.pipeline.robustness import robust_stage
from explorer.pipeline.run_context import Answer, Bands, Confirmation, Optimum, Plan, RunContext, Survey
from explorer.pipeline.scheduling import Background
from explorer.pipeline.tasks import OPTIMUM_RANK, build_tasks, code_version, design_tasks
from explorer.pipeline.thresholds import design_thresholds

__all__ = [
    "PoolWork",
    "start_pool",
    "survey_stage",
    "plan_stage",
    "search_stage",
    "pool_stage",
    "optimum_stage",
    "confirmation_stage",
    "datasheet_stage",
    "bands_stage",
    "answer_stage",
    "write_stage",
]


@dataclass
class PoolWork:
    """The confirmation's simulations, then the bands of its designs (:func:`pool_stage`)."""

    work: Background
    in_pool: bool  # run in the background on the pool (else already run here)

    @property
    def holds_pool(self) -> bool:
        """The background may still be using the pool (this process then works serially)."""
        return self.in_pool and not self.work.done


def _tune(ctx: RunContext, tasks: list, here: bool = False):
    """:func:`tune_tasks` of ``tasks`` in the run's context: on the run's backend, or here
    (serial) with ``here``; the progress bar as the run asks."""
    return tune_tasks(
        ctx.study,
        tasks,
        ctx.tests,
        ctx.requirements,
        ctx.cache,
        backend="serial" if here else ctx.backend,
        jobs=1 if here else ctx.jobs,
        scheduler=ctx.scheduler,
        progress=ctx.progress,
    )


def start_pool(ctx: RunContext) -> None:
    """Start the pool's workers while the sweep runs, when a fresh run's simulations call for it:
    the confirmation's and, with ``[unknowns]``, each design's band (samples x tests more)."""
    expected = ctx.top_k * len(ctx.tests.labels)
    if ctx.study.unknowns.enabled:
        expected *= 1 + ctx.study.unknowns.samples
    fresh = not any((ctx.out / "cache").glob("*.json"))
    if fresh and expected > 0 and expected >= ctx.min_parallel:
        ctx.warm = prewarm(ctx.backend, ctx.jobs)
        if ctx.warm is not None:
            ctx.background.append(ctx.warm)
            ctx.min_parallel = 0  # the pool is there: even a few simulations go to it


def survey_stage(ctx: RunContext) -> Survey:
    """Sweep and rank the design space; the yields, the distinct candidates and the references."""
    ds = ctx.study.design_space
    n = len(ds.A_r0.values()) * len(ds.d.values()) * ds.n_x0 * len(ctx.study.benders)
    axes = "A_r0 x d x x0 x bender" if ds.n_x0 > 1 else "A_r0 x d x bender"
    ctx.say(f"sweep {_count(n)} designs ({axes}) through the simplified model ...")
    with ctx.timed("sweep_rank_s"):
        sr = run_study(ctx.study)
        robust = robust_stage(ctx.study, sr, ctx.requirements, ctx.top_k)
    if robust is not None:
        ctx.timings.update(robust.timings)
    return Survey(sr, robust)


def plan_stage(ctx: RunContext, survey: Survey) -> Plan:
    """The confirmation's tasks (the candidates and the reference designs), each design with its
    own controller when the study tunes (``[tuning] mode = "auto"``)."""
    ranked, robust, k = survey.result.ranked, survey.robust, ctx.top_k
    tasks = []
    if k > 0 and len(ranked):
        tasks = build_tasks(ctx.study, robust.task_rows if robust is not None else ranked, ctx.tests, k)
    if robust is not None and k > 0:
        tasks += robust.reference_tasks(ctx.study, ctx.tests)
    if ctx.study.tuning.auto and tasks:
        n = len({t.rank for t in tasks})
        ctx.say(f"tuning {n} design{'s' if n != 1 else ''} on the full model ...")
        ctx.wait_for_pool()  # the tuning's jobs use the pool started for the run
    with ctx.timed("tuning_s"):
        tasks, tuned = _tune(ctx, tasks)
    return Plan(tasks, tuned)


def search_stage(ctx: RunContext, survey: Survey) -> tuple[Plan, object]:
    """With ``[search]``: confirm designs in rounds until ``top_k`` pass every requirement on
    every repeat, at nominal and across the band (:func:`explorer.analysis.search.run_search`),
    each round through the full model like the plain confirmation (tuned, tested, banded; on the
    pool; cached, so that a resumed run follows the same path). Returns the plan of every design
    confirmed, with the reference designs, and the search's result."""
    robust, ranked = survey.robust, survey.result.ranked
    spec = ctx.study.search
    done = Plan([], {})
    refs = robust.reference_tasks(ctx.study, ctx.tests) if robust is not None else []
    # the reference designs are tuned with the first round, in the same batch (their records
    # are cached, so the tuning after the loop reads them): alone after the loop, one design
    # kept one of two workers busy and the other idle
    beside = refs

    def evaluate(rows):
        nonlocal beside
        extra, beside = beside, []
        return _evaluate_round(ctx, rows, done, beside=extra)

    first = [int(r) for r in robust.task_rows["rank"]] if robust is not None else None
    n = ctx.tests.labels
    runs = len(n) * (1 + (ctx.study.unknowns.samples if ctx.study.unknowns.enabled else 0))
    cost = runs + (ctx.study.tuning.max_simulations if ctx.study.tuning.auto else 0)
    result = run_search(
        ranked,
        evaluate,
        ctx.requirements,
        top_k=ctx.top_k,
        budget=spec.budget,
        round_size=max(spec.round_size, len(first or ())),
        max_rounds=spec.max_rounds,
        seed=spec.seed,
        surrogate=spec.surrogate,
        min_separation=ctx.study.ranking.min_separation,
        first=first,
        cost_estimate=cost,
        log=ctx.say,
        memo=surrogate_memo(ctx.out / "cache"),
        map_fn=pool_map(ctx.backend, ctx.jobs, ctx.scheduler),
    )
    if robust is not None:  # the recommendation is made from every design the search confirmed
        confirmed = [int(r) for rd in result.rounds for r in rd.ranks]
        robust.result.candidates = ranked.set_index("rank").loc[confirmed].reset_index()
        refs, tuned = _tune(ctx, refs)
        done.tasks += refs
        done.tuned.update(tuned)
    return done, result


def _evaluate_round(ctx: RunContext, rows, done: Plan, beside=()) -> list:
    """One round of the search: the rows' designs tuned, tested and banded; one outcome each.
    ``beside``: tasks of other designs tuned in the same batch (cached for their own stage; not
    part of the round)."""
    study = ctx.study
    ctx.say(f"search: {len(rows)} designs through the full model ...")
    tasks = build_tasks(study, rows, ctx.tests, len(rows))
    # on the pool (loky, dask), each design's runs as soon as its tuning is known; else stage by stage
    made = _stream_round(ctx, tasks, list(beside)) or _staged_round(ctx, tasks, list(beside))
    ranks = {t.rank for t in tasks}
    tasks = made.tasks[: len(tasks)]
    tuned = {r: rec for r, rec in made.tuned.items() if r in ranks}
    results, bands = made.results, made.bands
    done.tasks += tasks
    done.tuned.update(tuned)
    samples = study.unknowns.samples if study.unknowns.enabled else 0
    outcomes = []
    for rank in dict.fromkeys(t.rank for t in tasks):
        ts = [t for t in tasks if t.rank == rank]
        recs = {t.label: results.get(t.key) or {} for t in ts}
        cost = len(ts) * (1 + samples) + int(tuned.get(rank, {}).get("n_simulations") or 0)
        outcomes.append(
            outcome_from_runs(
                rank,
                {label: r.get("metrics", {}) for label, r in recs.items()},
                {label: bool(r.get("success")) for label, r in recs.items()},
                ctx.requirements,
                band=bands.get(rank),
                simulations=cost,
            )
        )
    return outcomes


def _staged_round(ctx: RunContext, tasks: list, beside: list) -> StreamedRound:
    """A search round stage by stage: the tuning of every design (and ``beside``'s), then the
    tests, then the band runs, each stage on the run's backend."""
    kw = dict(backend=ctx.backend, jobs=ctx.jobs, scheduler=ctx.scheduler)
    with ctx.timed("tuning_s"):
        both, tuned = _tune(ctx, tasks + beside)
    mine = both[: len(tasks)]
    with ctx.timed("simulations_s"):
        results = run_tasks(
            mine,
            ctx.cache,
            **kw,
            progress=ctx.progress,
            min_parallel=ctx.min_parallel,
            stop=ctx.stop,
        )
    with ctx.timed("bands_pool_s"):
        known = band_simulations(
            ctx.study, mine, ctx.tests, ctx.cache, tuned, **kw, stop=ctx.stop, progress=ctx.progress
        )
        bands = band_results(ctx.study, mine, results, ctx.tests, ctx.cache, tuned, **kw, known=known)
    return StreamedRound(both, tuned, results, known, bands)


def _stream_round(ctx: RunContext, tasks: list, beside: list) -> StreamedRound | None:
    """:func:`explorer.pipeline.controllers.stream_round` of a search round on the run's loky
    pool (two jobs or more) or on its dask cluster; None where the round runs stage by stage
    instead (serial, one loky job, or a joblib that does not expose its pool), with the same
    records. On dask a design's tests and band runs go DASK_STREAM_CHUNK to a task: one task
    per run (about 20 ms each) measured no faster than stage by stage (the paper study's loop, 2
    workers: 183 s, the staged runs 157-200 s that hour)."""
    dask = ctx.backend == "dask"
    if not dask and (ctx.backend != "loky" or ctx.jobs < 2):
        return None
    opener = partial(dask_executor, ctx.jobs, ctx.scheduler) if dask else partial(loky_executor, ctx.jobs)
    with ExitStack() as stack:
        try:
            with ctx.timed("search_rounds_s"):
                return stream_round(
                    ctx.study,
                    tasks,
                    ctx.tests,
                    ctx.requirements,
                    ctx.cache,
                    lambda: stack.enter_context(opener()),
                    beside=beside,
                    progress=ctx.progress,
                    chunk=DASK_STREAM_CHUNK if dask else 1,
                    shared_files=not (dask and ctx.scheduler),
                    cancel_on_error=dask,  # loky_executor ends its own work on an error
                )
        except NoExecutor:
            return None  # raised before anything was submitted


def pool_stage(ctx: RunContext, plan: Plan) -> PoolWork:
    """The confirmation's simulations and then the bands of the same designs: in the background on
    the pool when the run has one (loky or dask, more than one job), else here and now."""

    def confirmation():
        ctx.wait_for_pool()
        with ctx.timed("simulations_s"):
            return run_tasks(
                plan.tasks,
                ctx.cache,
                backend=ctx.backend,
                jobs=ctx.jobs,
                scheduler=ctx.scheduler,
                progress=ctx.progress,
                min_parallel=ctx.min_parallel,
                stop=ctx.stop,
            )

    def bands():
        with ctx.timed("bands_pool_s"):
            return band_simulations(
                ctx.study,
                plan.tasks,
                ctx.tests,
                ctx.cache,
                plan.tuned,
                backend=ctx.backend,
                jobs=ctx.jobs,
                scheduler=ctx.scheduler,
                stop=ctx.stop,
                progress=ctx.progress,
            )

    if plan.tasks:
        n, m = len({t.key for t in plan.tasks}), len({t.rank for t in plan.tasks})
        where = f"{ctx.backend}, {ctx.jobs} jobs" if ctx.backend != "serial" else "serial"
        line = f"confirmation: {n} simulations of {m} designs ({where})"
        if ctx.study.unknowns.enabled:
            line += f", then their bands over the unknowns ({ctx.study.unknowns.samples} samples each)"
        ctx.say(line + " ...")
    work = Background(confirmation, bands, stop=ctx.stop)
    in_pool = ctx.backend != "serial" and ctx.jobs > 1 and bool(plan.tasks)
    if in_pool:
        ctx.background.append(work.start())
    else:
        work.run_here()
    return PoolWork(work, in_pool)


def optimum_stage(ctx: RunContext) -> Optimum:
    """With ``[optimise]``: the exact optimum (cvxpy; cached by content hash) and, when it is
    feasible, its own tuned runs, here (a handful, serial: the pool may be the background's)."""
    study = ctx.study
    if study.optimise is None:
        return Optimum(None, [], {}, {})
    ctx.say("optimiser (cvxpy): the exact optimum and its Pareto front ...")
    with ctx.timed("optimise_s"):
        opt = cached_optimise(study, ctx.out / "cache", optimise)
    if not (opt.feasible and ctx.top_k > 0):
        return Optimum(opt, [], {}, {})
    tasks = design_tasks(study, OPTIMUM_RANK, opt.optimum, ctx.tests, code_version())
    with ctx.timed("tuning_s"):
        tasks, tuned = _tune(ctx, tasks, here=True)
    records = run_tasks(tasks, ctx.cache, backend="serial", progress=ctx.progress, label="optimum")
    return Optimum(opt, tasks, records, tuned)


def confirmation_stage(
    ctx: RunContext, survey: Survey, plan: Plan, optimum: Optimum, pool: PoolWork, ans: Answer | None = None
) -> Confirmation:
    """The confirmation table (``confirmed.csv``: the simplified model's columns beside the full
    model's metrics and verdicts, the recommended design first) and ``requirements.csv``."""
    results = dict(pool.work.first())
    results.update(optimum.records)
    tasks = plan.tasks + optimum.tasks
    if not tasks:
        return Confirmation(tasks, results, None, None)
    with ctx.timed("threshold_s"):
        thresholds = design_thresholds(tasks, ctx.cache, code_version(), ctx.tests.step_hold)
    robust = survey.robust
    ranked = survey.result.ranked
    lookup = robust.lookup(ranked) if robust is not None else ranked  # references: negative ranks
    best = optimum.result.optimum if optimum.result is not None else None
    confirmed = confirm(lookup, results, tasks, ctx.requirements, optimum=best, thresholds=thresholds)
    # the simplified null leakage at the tests' own drive, with each controller's offset at null,
    # and at the bender state its drive test's loop left at null (from the stored history)
    offsets = {t.rank: t.system.compensation_offset() * t.system.amplifier.K_a for t in tasks}
    window = min(NULL_WINDOW_S, ctx.tests.step_zero)  # the full model's null window (step_metrics)
    confirmed = drive_columns(ctx.study, confirmed, offsets, _stored_null_state(ctx.out, window))
    verdicts = confirm_verdicts(lookup, results, tasks, ctx.requirements, optimum=best)
    if robust is not None:
        confirmed = robust.drive_yields(confirmed)
        confirmed = robust.label(confirmed)  # the recommendation, its row first
        if ans is not None:
            _settle_answer(ans, robust.recommendation)
            robust.recommendation = attach_answer(robust.recommendation, ans.record)
    return Confirmation(tasks, results, confirmed, verdicts)


def _stored_null_state(out, window):
    """(row, test label) -> the bender state at null over the last ``window`` [s] of that test's
    stored history (:func:`explorer.analysis.designs.drive_remnant.null_window_state`), None
    when the row names no history or its file cannot be read (missing, truncated, a column
    short): the loop's columns are then NaN, and the run goes on."""

    def state(row, label):
        name = row.get(f"history_at_{label}")
        if not isinstance(name, str) or not name:
            return None
        try:
            return null_window_state(load_history(out / name, NULL_STATE_COLUMNS), window)
        except (OSError, EOFError, KeyError, ValueError, zipfile.BadZipFile):
            return None

    return state


def _settle_answer(ans: Answer, recommendation: dict | None) -> None:
    """Name the run's recommended design in the answer when it is one of those that meet."""
    rank = ((recommendation or {}).get("design") or {}).get("rank")
    if (
        ans.record.get("meeting")
        and rank is not None
        and rank != (ans.record.get("design") or {}).get("rank")
    ):
        ans.record = answer(
            ans.search, min_yield=ans.min_yield, yield_model=ans.yield_model, prefer=int(rank)
        )


def datasheet_stage(ctx: RunContext, confirmation: Confirmation, pool: PoolWork) -> dict:
    """With ``[datasheet]``: the recommended (or every confirmed) design's datasheet; serially
    here while the background holds the pool for the bands, else on the run's backend."""
    if ctx.study.datasheet is None:
        return {}
    if ctx.study.unknowns.enabled:
        here = pool.holds_pool
    else:
        pool.work.second()  # no bands: the background ends with the confirmation
        here = False
    ctx.say(
        "datasheet of the recommended design ..."
        if ctx.study.datasheet.designs == "recommended"
        else "datasheets ..."
    )
    with ctx.timed("datasheet_s"):
        return run_datasheets(
            ctx.study,
            None,
            confirmation.confirmed,
            ctx.out,
            backend="serial" if here else ctx.backend,
            jobs=1 if here else ctx.jobs,
            scheduler=ctx.scheduler,
            progress=ctx.progress,
            tasks=confirmation.tasks,
        )


def bands_stage(
    ctx: RunContext, plan: Plan, optimum: Optimum, confirmation: Confirmation, pool: PoolWork
) -> Bands:
    """The bands of every confirmed design over the unknowns (the optimum's runs here, the rest from
    the background), the tuning, band and robust-verdict columns of ``confirmed``, ``bands.csv``."""
    if confirmation.confirmed is None:
        pool.work.second()
        return Bands(None, {}, {})
    tuned = {**plan.tuned, **optimum.tuned}
    with ctx.timed("bands_here_s"):
        known = band_simulations(ctx.study, optimum.tasks, ctx.tests, ctx.cache, tuned, progress=ctx.progress)
        known.update(pool.work.second())
        bands = band_results(
            ctx.study,
            confirmation.tasks,
            confirmation.results,
            ctx.tests,
            ctx.cache,
            tuned,
            backend=ctx.backend,
            jobs=ctx.jobs,
            known=known,
            scheduler=ctx.scheduler,
        )
    confirmed = add_tuning_columns(confirmation.confirmed, tuned)
    confirmed = add_band_columns(confirmed, bands, ctx.requirements)
    confirmed = robust_verdicts(confirmed, bands, ctx.requirements, ctx.study.unknowns.robust)
    files = {}
    if bands:
        files["bands"] = ctx.out / "bands.csv"
        write_csv_atomic(files["bands"], bands_table(bands, confirmed))
    return Bands(confirmed, bands, files)


def answer_stage(ctx: RunContext, survey: Survey, search) -> Answer | None:
    """The search's answer: ``status``, the nearest miss, the computed trade-offs, one sentence
    (:func:`explorer.analysis.search.tradeoffs.answer`); None without a search. When designs meet,
    the recommendation is made among them; when none does, it is the nearest miss (the
    confirmation stage attaches the answer)."""
    if search is None:
        return None
    study, robust = ctx.study, survey.robust
    with ctx.timed("answer_s"):
        ym = YieldModel.from_study(study, ctx.requirements) if robust is not None else None
        ans = answer(search, min_yield=study.ranking.min_yield, yield_model=ym)
    if robust is not None:
        cand = robust.result.candidates
        miss = ((ans.get("nearest_miss") or {}).get("design") or {}).get("rank")
        keep = ans.get("meeting") or ([miss] if miss is not None else [])
        if cand["rank"].isin(keep).any():
            robust.result.candidates = cand[cand["rank"].isin(keep)].reset_index(drop=True)
    return Answer(search, ym, study.ranking.min_yield, ans)


def _count(n: int) -> str:
    """A count with a space between thousands: 102 366."""
    return f"{n:,}".replace(",", " ")


def write_stage(
    ctx: RunContext,
    survey: Survey,
    optimum: Optimum,
    confirmation: Confirmation,
    bands: Bands,
    sheets: dict,
    ans: Answer | None = None,
):
    """Write the run's tables and records; (the final ranking, the files written)."""
    out, confirmed = ctx.out, bands.confirmed
    final = final_ranking(survey.result.ranked, confirmed)
    files = {"ranked": out / "ranked.csv", "study": out / "study.json", **bands.files}
    write_csv_atomic(files["ranked"], final)
    if confirmed is not None:
        files["confirmed"] = out / "confirmed.csv"
        write_csv_atomic(files["confirmed"], confirmed)
        files["requirements"] = out / "requirements.csv"
        write_csv_atomic(files["requirements"], confirmation.verdicts)
    write_text_atomic(files["study"], resolved_study_json(ctx.study, ctx.requirements))
    if optimum.result is not None:
        files["pareto"] = out / "pareto.csv"
        files["optimum"] = out / "optimum.json"
        write_csv_atomic(files["pareto"], optimum.result.pareto)
        write_text_atomic(files["optimum"], dumps(optimum.result.to_json_dict()["optimum"]) + "\n")
    files.update(sheets)
    if ans is not None:  # the search: every design it confirmed, round by round, and why it stopped
        files["search"] = out / "search.csv"
        write_csv_atomic(files["search"], ans.search.table())
        files["search_json"] = out / "search.json"
        write_text_atomic(files["search_json"], dumps(ans.search.to_json_dict()) + "\n")
    if survey.robust is not None:  # one design to build, and why (recommendation.json)
        files.update(survey.robust.write(out, confirmed, ctx.requirements))
    return final, files
