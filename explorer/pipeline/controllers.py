"""Tuning and bands in the pipeline.

* :func:`tune_tasks`: with ``[tuning] mode = "auto"`` each confirmed design's controller is
  tuned on the full model (:func:`explorer.analysis.control.tuning.tune_system`, a design is one job) before its
  tests run; the confirmation's tasks are rebuilt with the tuned controller, so the tuned gains
  are part of every cache key. A design's tuning is one job (its own batches of runs are short
  and depend on each other, so they stay together): in joblib's loky pool, the one the
  confirmation's simulations use (``[execution] backend = "loky"``, ``jobs``), on the run's dask
  cluster (``backend = "dask"``), or in this process (serial, or one design); each design's
  result is cached in ``cache/tuning/<key>.json`` (key: the design, the tests, the requirements,
  the tuning settings and the code).
* :func:`stream_round`: a search round on the loky pool or the dask cluster, streamed: each
  design's tests and band runs queued as soon as its own tuning is known (on dask several to a
  task), its band assembled as its last run arrives; the same records, stored in the same
  places, as the stages one after the other.
* :func:`band_results`: with ``[unknowns] enabled`` every confirmed design's tests also run at
  the Sobol sample of the unknowns (:mod:`explorer.analysis.control.bands`); the nominal point is the
  confirmation's own run. Runs cached in ``cache/bands/<key>.json``.
* :func:`add_tuning_columns`, :func:`add_band_columns`, :func:`robust_verdicts`: the columns
  of ``confirmed.csv`` (gains; ``<metric>_at_<test>_min`` / ``_max``; the requirements at the
  band's worst case, which decide the status with ``[unknowns] robust = true``);
  :func:`bands_table`: ``bands.csv``, one row per design, test and metric.
"""

from __future__ import annotations

import hashlib
import json
import math
import queue
import time
from contextlib import nullcontext
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pandas as pd
from joblib import delayed

from explorer.analysis.control.bands import band_from_runs, sample_unknowns
from explorer.analysis.control.tuning import GAINS, TuningSpec, step_tests, tune_system
from explorer.core.errors import NUMERICAL_FAILURES, ExplorerError
from explorer.core.io import write_text_atomic
from explorer.core.sources import source_hash
from explorer.inputs.study.tests import WORST_SUFFIX
from explorer.physics.transient import StepTest
from explorer.physics.unknowns import apply_unknowns, compensation_unknowns, nominal_values
from explorer.pipeline.checks import checked_metric
from explorer.pipeline.executors import _run_one, band_one, pool_calls, run_session, task_meta
from explorer.pipeline.progress import Progress
from explorer.pipeline.scheduling import stoppable_batches
from explorer.pipeline.tasks import Task, bench_tests, code_version, task_key

__all__ = [
    "tune_tasks",
    "stream_round",
    "StreamedRound",
    "band_results",
    "band_simulations",
    "add_tuning_columns",
    "add_band_columns",
    "robust_verdicts",
    "bands_table",
    "BAND_METRICS",
    "GAIN_COLUMNS",
    "tuning_version",
]

#: confirmed.csv columns of the controller: (column, Controller field, display factor from SI)
GAIN_COLUMNS = (
    ("K_p_V_per_mm", "K_p", 1e-3),
    ("K_I_V_per_mm_s", "K_I", 1e-3),
    ("K_D_V_s_per_mm", "K_D", 1e-3),
    ("filter_coefficient_per_s", "filter_coefficient", 1.0),
)

#: metrics whose band goes into confirmed.csv (beyond those a requirement bounds)
BAND_METRICS = (
    "rise_time_ms",
    "overshoot_pct",
    "settling_time_ms",
    "steady_state_error_um",
    "hold_ripple_um",
    "q_null_lpm",
    "x_open_max_mm",
    "v_max_mps",
    "qv_max_lpm",
    "phase_lag_deg",
)


def tuning_version() -> str:
    """The full model's code version and the tuning/sensitivity code, with the requirement checks
    that score a tuning (explorer.inputs.study.requirements): part of their cache keys."""
    return source_hash(
        "explorer.analysis.control.tuning",
        "explorer.analysis.control.bands",
        "explorer.physics.unknowns",
        "explorer.inputs.study.requirements",
        seed=code_version(),
    )


@dataclass(frozen=True)
class TuningJob:
    """What a design's tuning depends on beyond the design: settings, tests, requirements."""

    spec: TuningSpec
    tests: tuple
    requirements: tuple

    kind = "tuning"


class BandItem(NamedTuple):
    """One band run to make or read: the design's rank, the sample point, the test's label, the
    run's cache key, the design's system at the point's values of the unknowns, the test."""

    rank: int
    point: int
    label: str
    key: str
    system: Any
    test: Any


@dataclass(frozen=True)
class BandRun:
    """A band run: the test, marked so that its key differs from the confirmation's."""

    test: object

    kind = "band"


def _read(path: Path):
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def _tune_one(system, tests, requirements, spec) -> dict:
    t0 = time.perf_counter()
    try:
        r = tune_system(system, tests, requirements, spec)
        rec = {
            "success": True,
            "message": "",
            "gains": r.gains,
            "anti_windup": r.anti_windup,
            "structure": r.structure,
            "feasible": r.feasible,
            "worst_rise_time_ms": r.worst_rise_time_ms,
            "missed": r.missed,
            "start_worst_rise_time_ms": r.start_worst_rise_time_ms,
            "start_missed": r.start_missed,
            "margin": r.margin,
            "margin_met": r.margin_met,
            "margin_missed": r.margin_missed,
            "n_candidates": r.n_candidates,
            "n_simulations": r.n_simulations,
        }
    except (ExplorerError, *NUMERICAL_FAILURES) as exc:
        # a tuning this design's numbers defeat is data (the design keeps the study's gains, and the
        # record is cached: the same inputs fail the same way); any other exception is a bug and
        # propagates, never cached
        rec = {
            "success": False,
            "message": f"{type(exc).__name__}: {exc}",
            "feasible": False,
            "missed": [],
            "n_simulations": 0,
        }
    rec["wall_s"] = time.perf_counter() - t0
    return rec


def _on_pool(backend: str, jobs: int, n: int) -> bool:
    """Whether ``n`` jobs go to the pool (:func:`explorer.pipeline.executors.pool_calls`): the dask
    cluster, or loky's with two jobs or more; a lone job runs here."""
    return n > 1 and (backend == "dask" or (backend == "loky" and jobs > 1))


def _first_system(tasks) -> dict:
    out: dict = {}
    for t in tasks:
        out.setdefault(t.rank, t.system)
    return out


def tune_tasks(
    study,
    tasks: list[Task],
    tests,
    requirements,
    cache,
    *,
    backend: str = "serial",
    jobs: int = 1,
    scheduler: str | None = None,
    progress: bool | None = None,
) -> tuple[list[Task], dict]:
    """(tasks with each design's tuned controller, rank -> tuning record). ``tests``: the
    resolved ``[tests]``; ``requirements``: those in force. With ``[tuning] mode = "fixed"``
    the tasks are returned as they are and each record says so. A design's tuning is one job:
    on the loky pool, on the dask cluster (``scheduler``, or a LocalCluster: the run's,
    :func:`explorer.pipeline.executors.dask_session`) or here. ``progress``: a bar of the
    designs tuned, on a terminal."""
    plan = _tuning_plan(study, tasks, tests, requirements, cache)
    if plan.args is None:
        return tasks, plan.records
    todo, records = plan.todo, plan.records
    calls = (delayed(_tune_one)(s, *plan.args) for _r, _k, s in todo)
    if _on_pool(backend, jobs, len(todo)):  # in order, each as it is done (for the bar)
        where = pool_calls(calls, backend, jobs, scheduler)
    else:
        where = nullcontext(_tune_one(s, *plan.args) for _r, _k, s in todo)
    with where as outs, Progress(len(todo), progress, label="tuning", unit="design") as bar:
        for (rank, key, _s), rec in zip(todo, outs, strict=True):
            records[rank] = plan.store(key, rec)
            bar.step()
    return _with_tuned_controllers(tasks, records), records


@dataclass
class _TuningPlan:
    """The tuning of a batch of designs: ``records`` (rank -> record) of those known (cached,
    or not tuned: mode "fixed", no step test), ``todo`` [(rank, key, system)] of those to tune
    with ``_tune_one(system, *args)`` (``args`` None: none is tuned), ``folder`` of the records."""

    records: dict
    todo: list
    args: tuple | None
    folder: Path

    def store(self, key: str, rec: dict) -> dict:
        """Write a tuning's record to ``tuning/<key>.json`` (atomically) and return it."""
        rec["mode"] = "auto"
        self.folder.mkdir(parents=True, exist_ok=True)
        write_text_atomic(self.folder / f"{key}.json", json.dumps(rec, indent=1, allow_nan=True))
        return rec


def _tuning_plan(study, tasks: list[Task], tests, requirements, cache) -> _TuningPlan:
    tuning = study.tuning
    systems = _first_system(tasks)
    folder = cache.dir / "tuning"
    if not tuning.auto:
        return _TuningPlan({rank: _fixed_record(s) for rank, s in systems.items()}, [], None, folder)
    spec = TuningSpec(**tuning.spec_kwargs())
    steps = step_tests(bench_tests(tests))
    if not steps:
        records = {
            rank: {"mode": "fixed", "success": False, "message": "no step test to tune on"}
            for rank in systems
        }
        return _TuningPlan(records, [], None, folder)
    reqs = tuple(requirements)
    job = TuningJob(spec, tuple(steps), reqs)
    version = tuning_version()
    records, todo = {}, []
    for rank, system in systems.items():
        key = task_key(system, job, version)
        rec = _read(folder / f"{key}.json")
        if rec is None:
            todo.append((rank, key, system))
        else:
            records[rank] = rec
    return _TuningPlan(records, todo, (steps, reqs, spec), folder)


@dataclass
class StreamedRound:
    """What :func:`stream_round` made: ``tasks`` (the round's and ``beside``'s, with their tuned
    controllers), ``tuned`` (rank -> tuning record), ``results`` (key -> simulation record of the
    round's tasks), ``band_records`` (key -> band run record) and ``bands`` (rank ->
    :class:`explorer.analysis.control.bands.BandResult` of each of the round's designs; empty
    when ``[unknowns]`` is disabled)."""

    tasks: list
    tuned: dict
    results: dict
    band_records: dict
    bands: dict


def stream_round(
    study,
    tasks: list[Task],
    tests,
    requirements,
    cache,
    executor,
    *,
    beside: list[Task] = (),
    progress: bool | None = None,
    chunk: int = 1,
    shared_files: bool = True,
    cancel_on_error: bool = True,
) -> StreamedRound:
    """A search round on a pool, streamed: each design's tuning first, then, as each tuning
    arrives, that design's tests and band runs, all in the pool's one queue (behind the tunings
    still waiting), so that no worker idles while the slowest tuning finishes; and each design's
    band assembled here as soon as its last run arrives, while the pool runs the others'.

    The records are those of :func:`tune_tasks`, :func:`explorer.pipeline.executors.run_tasks`
    and :func:`band_simulations` run in turn (each call is the same function of the same
    arguments), stored where they store them, each the moment it arrives, so that those stages
    (a rerun, a resumed run) read them back; each band is :func:`band_results` of its design.

    ``executor()``: the pool as a ``concurrent.futures`` executor (or anything whose ``submit``
    returns futures with ``add_done_callback``, ``result`` and ``cancel``: a dask client's),
    asked for only when there is something to run. ``beside``: tasks of other designs tuned in
    the same queue, not run. ``chunk``: a design's tests and band runs go to the pool ``chunk``
    at a time, each group one call run in turn (:func:`_run_calls`; on dask, where a task costs
    more than a 20 ms run's share of its overhead); each run's record is the same either way.
    ``shared_files``: the workers write the time histories into the cache themselves (every
    local pool); else the histories travel back with the records (a remote cluster). A call
    that raises, or Ctrl-C, cancels what has not started and raises; with ``cancel_on_error``
    False the executor's own exit does it instead (:func:`explorer.pipeline.executors.loky_executor`
    ends its workers, which fails every pending future: a future cancelled before that breaks
    loky's shutdown, whose manager thread then dies with the workers still running)."""
    every = list(tasks) + list(beside)
    plan = _tuning_plan(study, every, tests, requirements, cache)
    records = plan.records
    tuning = plan.args is not None  # else the tasks keep their controllers, as tune_tasks returns them
    run_ranks = list(dict.fromkeys(t.rank for t in tasks))
    by_rank = {r: [t for t in tasks if t.rank == r] for r in run_ranks}
    out = StreamedRound([], records, {}, {}, {})
    band_dir = cache.dir / "bands"
    pending: dict = {}
    pool: list = []
    left: dict = {}  # rank -> runs of the design not yet stored
    designs: dict = {}  # rank -> the design's tasks with its controller
    waiting: dict = {}  # key of a run in the pool -> the designs waiting for it
    arrivals: queue.SimpleQueue = queue.SimpleQueue()  # each future as it is done

    def submit(fn, *args, what):
        if not pool:
            pool.append(executor())
        fut = pool[0].submit(fn, *args)
        pending[fut] = what
        fut.add_done_callback(arrivals.put)

    def controlled(ts, rank):
        return _with_tuned_controllers(ts, {rank: records[rank]}) if tuning else list(ts)

    def need(rank, key, store, read, fresh, fn, *args, what):
        """The design needs the record ``key``: in ``store`` (this round's records), stored
        before (``read(key)``), in the pool for another design, or to run (``fn(*args)``,
        appended to ``fresh``); a key asked for twice runs once."""
        if key not in store and key not in waiting:
            rec = read(key)
            if rec is not None:
                store[key] = rec
        if key in store:
            bar.step()
        elif key in waiting:
            waiting[key].append(rank)
            left[rank] += 1
        else:
            waiting[key] = [rank]
            left[rank] += 1
            fresh.append((fn, args, what))

    def read_band(key):
        return _read(band_dir / f"{key}.json")

    hist_dir = cache.hist if shared_files else None

    def follow(rank):
        """The design's tests and band runs, once its controller is known: to the pool in
        groups of ``chunk``."""
        design = designs[rank] = controlled(by_rank[rank], rank)
        left[rank] = 0
        fresh: list = []
        for t in design:
            need(rank, t.key, out.results, cache.get, fresh, _run_one, t, hist_dir, what=("run", t))
        if study.unknowns.enabled:
            for it in _band_plan(study, design, tests, {rank: records[rank]})[3]:
                need(
                    rank,
                    it.key,
                    out.band_records,
                    read_band,
                    fresh,
                    band_one,
                    it.system,
                    it.test,
                    what=("band", it),
                )
        if chunk <= 1:
            for fn, args, what in fresh:
                submit(fn, *args, what=what)
        else:
            for i in range(0, len(fresh), chunk):
                group = fresh[i : i + chunk]
                submit(
                    _run_calls, [(fn, args) for fn, args, _ in group], what=("calls", [w for *_, w in group])
                )
        arrived(rank, 0)

    def landed(kind, item, value):
        """A test's or a band run's record: stored, and counted for every design waiting for it."""
        if kind == "run":
            key, rec = value
            out.results[key] = cache.put(key, rec, task_meta(item))
        else:
            key = item.key
            out.band_records[key] = _store_band(band_dir, key, value)
        for rank in waiting.pop(key):
            arrived(rank)

    def arrived(rank, n=1):
        left[rank] -= n
        bar.step(n)
        if left[rank] == 0 and study.unknowns.enabled:  # the design's last run: its band, here
            got = band_results(
                study, designs[rank], out.results, tests, cache, {rank: records[rank]}, known=out.band_records
            )
            out.bands[rank] = got[rank]

    per_design = len(bench_tests(tests)) * (1 + (study.unknowns.samples if study.unknowns.enabled else 0))
    bar = Progress(len(plan.todo) + per_design * len(run_ranks), progress, label="search round")
    try:
        for rank, key, system in plan.todo:
            submit(_tune_one, system, *plan.args, what=("tune", (rank, key)))
        for rank in run_ranks:
            if rank in records:
                follow(rank)
        while pending:
            try:
                fut = arrivals.get(timeout=0.5)  # a timeout: Ctrl-C is seen while waiting
            except queue.Empty:
                continue
            kind, item = pending.pop(fut)
            value = fut.result()  # a bug in a call raises here
            if kind == "tune":
                rank, key = item
                records[rank] = plan.store(key, value)
                bar.step()
                if rank in by_rank:
                    follow(rank)
                continue
            if kind == "calls":
                for (kind_i, item_i), value_i in zip(item, value, strict=True):
                    landed(kind_i, item_i, value_i)
            else:
                landed(kind, item, value)
    except BaseException:
        if cancel_on_error:
            for fut in pending:
                fut.cancel()  # what has not started; what runs ends in its worker, unstored
        raise
    finally:
        bar.close()
    out.tasks = _with_tuned_controllers(every, records) if tuning else every
    return out


def _run_calls(calls) -> list:
    """Several calls as one task of a pool, in turn: ``[(fn, args), ...]`` -> their values."""
    return [fn(*args) for fn, args in calls]


def _fixed_record(system) -> dict:
    """The tuning record of a design confirmed with the study's own gains (mode "fixed")."""
    return {
        "mode": "fixed",
        "success": True,
        "gains": {g: getattr(system.controller, g) for g in GAINS},
        "anti_windup": system.controller.anti_windup,
        "structure": system.controller.structure,
    }


def _with_tuned_controllers(tasks: list[Task], records: dict) -> list[Task]:
    """The tasks with each design's tuned controller (a failed tuning keeps the study's)."""
    version_sim = code_version()
    out = []
    for t in tasks:
        rec = records[t.rank]
        if not rec.get("success"):
            out.append(t)
            continue
        sysg = t.system.with_(**controller_kwargs(rec))
        out.append(Task(task_key(sysg, t.test, version_sim), t.rank, t.label, sysg, t.test))
    return out


def controller_kwargs(rec: dict) -> dict:
    """The ``TransientSystem.with_`` arguments of a tuning record's controller."""
    kw = {f"controller__{g}": float(rec["gains"][g]) for g in GAINS}
    kw["controller__anti_windup"] = rec["anti_windup"]
    if rec.get("structure"):
        kw["controller__structure"] = rec["structure"]
    return kw


def _band_plan(study, tasks: list[Task], tests, tuned: dict):
    """(labelled tests, per_rank {rank: {"system", "tasks"}}, plan {rank: (unknowns, sample)},
    todo [:class:`BandItem`]) of the bands of ``tasks``' designs."""
    spec = study.unknowns
    labelled = bench_tests(tests)
    version = tuning_version()
    per_rank: dict = {}
    todo = []
    for t in tasks:
        per_rank.setdefault(t.rank, {"system": t.system, "tasks": {}})["tasks"][t.label] = t
    plan = {}
    for rank, d in per_rank.items():
        auto = (tuned.get(rank) or {}).get("mode") == "auto"
        # a dead-band compensation's offset meets the bender and x0 of each sample
        unknowns = spec.for_tuning(auto) + compensation_unknowns(d["system"])
        sample = sample_unknowns(unknowns, spec.samples, spec.seed)
        plan[rank] = (unknowns, sample)
        # a band run is the design's system with the sample's values of the unknowns: its key is the
        # design's key for the test and those values (serialising each of the ~100 systems a design
        # has, the old key, cost a rerun seconds)
        base = {label: task_key(d["system"], BandRun(test), version) for label, test in labelled}
        for i, values in enumerate(sample):
            sys_i = apply_unknowns(d["system"], values, unknowns)
            vals = json.dumps({k: repr(float(v)) for k, v in sorted(values.items())}, separators=(",", ":"))
            for label, test in labelled:
                key = hashlib.sha256(f"{base[label]}|{vals}".encode()).hexdigest()[:32]
                todo.append(BandItem(rank, i, label, key, sys_i, test))
    return labelled, per_rank, plan, todo


def band_simulations(
    study,
    tasks: list[Task],
    tests,
    cache,
    tuned: dict,
    *,
    backend: str = "serial",
    jobs: int = 1,
    known: dict | None = None,
    stop=None,
    progress: bool | None = None,
    scheduler: str | None = None,
) -> dict:
    """Run (or read from the cache) every band run of ``tasks``' designs; ``{key: record}``, each
    stored in the cache the moment it returns (on the run's backend; ``scheduler``: dask's).
    ``known``: records already in hand (by key). ``stop``: a threading.Event; once set, no
    further run is started (those finished are kept). The run calls it early, in the
    background, as soon as the designs are known, so that the pool does not idle while the
    optimiser and the confirmation's bookkeeping run here; the band itself
    (:func:`band_results`) is assembled later from these records."""
    if not study.unknowns.enabled or not tasks:
        return {}
    todo = _band_plan(study, tasks, tests, tuned)[3]
    return _run_band_todo(todo, cache, backend, jobs, known, stop, progress, scheduler)


def _store_band(folder: Path, key: str, rec: dict) -> dict:
    """Write a band run's record to ``bands/<key>.json`` (atomically) and return it."""
    folder.mkdir(parents=True, exist_ok=True)
    write_text_atomic(folder / f"{key}.json", json.dumps(rec, allow_nan=True))
    return rec


def _run_band_todo(
    todo,
    cache,
    backend: str,
    jobs: int,
    known: dict | None,
    stop=None,
    progress: bool | None = None,
    scheduler: str | None = None,
) -> dict:
    folder = cache.dir / "bands"
    recs: dict = {}
    missing = []
    for item in todo:
        rec = (known or {}).get(item.key) or _read(folder / f"{item.key}.json")
        if rec is None:
            missing.append(item)
        else:
            recs[item.key] = rec

    bar = Progress(len(missing), progress, label="bands")

    def store(it, rec):
        recs[it.key] = _store_band(folder, it.key, rec)
        bar.step()

    with bar:
        if _on_pool(backend, jobs, len(missing)):
            # on dask, the batches on one client: the run's, or one for this call (outside a run)
            with run_session(backend, jobs, scheduler):
                for part in stoppable_batches(missing, stop):
                    calls = (delayed(band_one)(it.system, it.test) for it in part)
                    with pool_calls(calls, backend, jobs, scheduler, batch_size=4) as outs:
                        for it, rec in zip(part, outs, strict=True):
                            store(it, rec)
        else:
            for it in missing:
                if stop is not None and stop.is_set():
                    break
                store(it, band_one(it.system, it.test))
    return recs


def band_results(
    study,
    tasks: list[Task],
    results: dict,
    tests,
    cache,
    tuned: dict,
    *,
    backend: str = "serial",
    jobs: int = 1,
    known: dict | None = None,
    scheduler: str | None = None,
) -> dict:
    """rank -> :class:`explorer.analysis.control.bands.BandResult` of every design of ``tasks`` (their
    systems as confirmed, tuned or not); ``results``: the confirmation's records (the nominal
    point); ``known``: band records already run (:func:`band_simulations`). Empty when
    ``[unknowns]`` is disabled."""
    if not study.unknowns.enabled:
        return {}
    labelled, per_rank, plan, todo = _band_plan(study, tasks, tests, tuned)
    recs = _run_band_todo(todo, cache, backend, jobs, known, scheduler=scheduler)
    out = {}
    for rank, d in per_rank.items():
        unknowns, sample = plan[rank]
        records = {}
        for label, _test in labelled:
            t = d["tasks"].get(label)
            nom = results.get(t.key) if t is not None else None
            records[(-1, label)] = _nominal_record(nom, cache, label, labelled)
        for item in todo:
            if item.rank == rank:
                rec = recs[item.key]
                env = rec.get("envelope")
                records[(item.point, item.label)] = {
                    "success": rec.get("success"),
                    "metrics": rec.get("metrics", {}),
                    "X_envelope": None if env is None else (np.array(env[0]), np.array(env[1])),
                }
        out[rank] = band_from_runs(records, labelled, unknowns, sample, nominal_values(d["system"], unknowns))
    return out


def _nominal_record(rec, cache, label, labelled) -> dict:
    """The confirmation's record of a test as a band record (its X envelope from the history)."""
    if not rec or not rec.get("success"):
        return {"success": False, "metrics": {}, "X_envelope": None}
    env = None
    hf = rec.get("history_file")
    test = dict(labelled).get(label)
    if hf and isinstance(test, StepTest):
        path = cache.dir.parent / hf
        try:
            with np.load(path, allow_pickle=False) as data:
                t = np.asarray(data["t_ms"]) * 1e-3
                X = np.asarray(data["X_mm"]) * 1e-3
            tt = np.linspace(float(t[0]), float(t[-1]), 600)
            env = (tt, np.interp(tt, t, X))
        except (OSError, KeyError, ValueError):
            env = None
    return {"success": True, "metrics": rec.get("metrics", {}), "X_envelope": env}


def add_tuning_columns(confirmed: pd.DataFrame, tuned: dict) -> pd.DataFrame:
    """confirmed.csv with the controller of each design: ``tuning`` (auto/fixed), the gains in
    display units (:data:`GAIN_COLUMNS`), ``anti_windup``, ``controller_structure``, and for a tuned design
    ``tuning_feasible``, ``tuning_missed`` (the step requirements as written the best gains
    miss, a set point never reached on a repeat included, named by its repeat),
    ``tuning_margin_met`` (they also meet the requirements tightened by ``[tuning] margin``,
    which the search aimed at), ``tuning_simulations`` and ``fixed_worst_rise_time_ms`` (the
    study's gains, for comparison)."""
    if confirmed is None or not len(confirmed):
        return confirmed
    cols: dict = {
        c: []
        for c in (
            "tuning",
            *[g[0] for g in GAIN_COLUMNS],
            "anti_windup",
            "controller_structure",
            "tuning_feasible",
            "tuning_missed",
            "tuning_margin_met",
            "tuning_simulations",
            "fixed_worst_rise_time_ms",
        )
    }
    for rank in confirmed["rank"]:
        rec = tuned.get(int(rank)) or {}
        gains = rec.get("gains") or {}
        cols["tuning"].append(rec.get("mode", ""))
        for col, g, f in GAIN_COLUMNS:
            cols[col].append(float(gains[g]) * f if g in gains else math.nan)
        cols["anti_windup"].append(rec.get("anti_windup", ""))
        cols["controller_structure"].append(rec.get("structure", "pid"))
        auto = rec.get("mode") == "auto"
        cols["tuning_feasible"].append(bool(rec.get("feasible")) if auto else None)
        cols["tuning_missed"].append(
            "; ".join(rec.get("missed", []))
            if auto
            else (rec.get("message", "") if not rec.get("success", True) else "")
        )
        cols["tuning_margin_met"].append(bool(rec.get("margin_met")) if auto else None)
        cols["tuning_simulations"].append(int(rec.get("n_simulations", 0)) if auto else 0)
        cols["fixed_worst_rise_time_ms"].append(
            rec.get("start_worst_rise_time_ms", math.nan) if auto else math.nan
        )
    out = confirmed.copy()
    for k, v in cols.items():
        out[k] = v
    return out


def _band_metric_names(requirements) -> list[str]:
    names = list(BAND_METRICS)
    for r in requirements:
        # the metric, and the worst repeat's that the requirement is checked against
        for m in (r.metric, checked_metric(r.metric, {r.metric + WORST_SUFFIX})):
            if m not in names:
                names.append(m)
    return names


def add_band_columns(confirmed: pd.DataFrame, bands: dict, requirements=()) -> pd.DataFrame:
    """confirmed.csv with ``<metric>_at_<test>_min`` and ``_max`` for the metrics of
    :data:`BAND_METRICS` and every metric a requirement bounds (the nominal is
    ``<metric>_at_<test>``), and ``band_samples`` (sample points, the nominal excluded)."""
    if confirmed is None or not len(confirmed) or not bands:
        return confirmed
    names = set(_band_metric_names(requirements))
    new: dict = {}
    for i, rank in enumerate(confirmed["rank"]):
        br = bands.get(int(rank))
        if br is None:
            continue
        new.setdefault("band_samples", {})[i] = len(br.sample)
        new.setdefault("band_failed_runs", {})[i] = br.n_failed
        for b in br.bands:
            if b.metric in names:
                new.setdefault(f"{b.metric}_at_{b.test}_min", {})[i] = b.min
                new.setdefault(f"{b.metric}_at_{b.test}_max", {})[i] = b.max
    cols = {col: [vals.get(i, math.nan) for i in range(len(confirmed))] for col, vals in new.items()}
    out = confirmed.copy()
    for col in [c for c in cols if c in out.columns]:  # a column already there keeps its place
        out[col] = cols.pop(col)
    # the new columns joined at once (one by one they fragment the frame: pandas warns)
    return pd.concat([out, pd.DataFrame(cols, index=out.index)], axis=1) if cols else out


def robust_verdicts(confirmed: pd.DataFrame, bands: dict, requirements, robust: bool) -> pd.DataFrame:
    """The requirements checked at the band's worst case (the largest value against an upper
    bound, the smallest against a lower one, both for a range): ``robust_status`` (pass/fail,
    "" without a band) and ``robust_failed``. With ``robust`` a design that passes at the
    nominal but not over the band becomes ``fail`` (``confirmed_status``, ``requirements_pass``
    and ``failed_requirements`` say so); a nominal failure stays a failure."""
    if confirmed is None or not len(confirmed) or not bands:
        return confirmed
    status, failed = [], []
    for rank in confirmed["rank"]:
        br = bands.get(int(rank))
        if br is None:
            status.append("")
            failed.append("")
            continue
        index = {(b.test, b.metric): b for b in br.bands}
        fails = []
        for r in requirements:
            # every repeat counts: the band of the metric checked (the worst repeat's of a step)
            reported = {m for t, m in index if t == r.test}
            b = index.get((r.test, checked_metric(r.metric, reported)))
            if b is None:
                continue
            values = []
            if r.max is not None:
                values.append(b.max)
            if r.min is not None:
                values.append(b.min)
            for v in values:
                verdict, detail = r.verdict(v)
                if verdict != "met":
                    fails.append(f"{r.name} at the band's worst case: {detail}")
                    break
        status.append("fail" if fails else "pass")
        failed.append("; ".join(fails))
    out = confirmed.copy()
    out["robust_status"] = status
    out["robust_failed"] = failed
    if robust:
        demote = (out["confirmed_status"] == "pass") & (out["robust_status"] == "fail")
        out.loc[demote, "confirmed_status"] = "fail"
        if "requirements_pass" in out:
            out.loc[demote, "requirements_pass"] = False
        if "failed_requirements" in out:
            out.loc[demote, "failed_requirements"] = out.loc[demote, "robust_failed"]
    return out


def bands_table(bands: dict, confirmed: pd.DataFrame | None = None) -> pd.DataFrame:
    """bands.csv: rank, bender, test, metric, nominal, min, max, driver (the unknown most
    rank-correlated with the metric), rho."""
    rows = []
    bender = {}
    if confirmed is not None and len(confirmed):
        bender = dict(zip(confirmed["rank"], confirmed["bender"]))
    for rank, br in bands.items():
        for b in br.bands:
            rows.append(
                {
                    "rank": rank,
                    "bender": bender.get(rank, ""),
                    "test": b.test,
                    "metric": b.metric,
                    "nominal": b.nominal,
                    "min": b.min,
                    "max": b.max,
                    "driver": b.driver,
                    "rho": b.rho,
                }
            )
    return pd.DataFrame(
        rows, columns=["rank", "bender", "test", "metric", "nominal", "min", "max", "driver", "rho"]
    )
