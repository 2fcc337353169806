"""Datasheets through the pipeline: every frequency point, step, hold and curve of
:mod:`explorer.datasheet` becomes a :class:`~explorer.pipeline.tasks.Task` run by the pipeline's
executors (serial, loky, dask: value for value the same) and kept in its cache, so a second
datasheet of the same design costs no simulation.

``explorer run`` calls :func:`run_datasheets` when the study has a ``[datasheet]`` table;
``explorer datasheet`` calls :func:`write_design_datasheet` for one design.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from explorer.analysis.bench.testbench import Datasheet, build_datasheet, history_from_frame
from explorer.core.units import DISPLAY_FACTOR as F
from explorer.inputs.study.datasheet import DatasheetSettings
from explorer.physics.transient import system_from_study
from explorer.pipeline.cache import Cache
from explorer.pipeline.executors import run_session, run_tasks
from explorer.pipeline.tasks import Task, code_version, task_key
from explorer.plots.datasheet_page import write_datasheet

__all__ = [
    "pipeline_runner",
    "write_design_datasheet",
    "run_datasheets",
    "datasheet_designs",
    "system_of_row",
]


def pipeline_runner(
    cache: Cache,
    *,
    backend: str = "serial",
    jobs: int = 1,
    scheduler: str | None = None,
    progress: bool | None = None,
    min_parallel: int = 0,
    rank: int = 0,
    stats: dict | None = None,
):
    """A datasheet runner (see :func:`explorer.datasheet.build_datasheet`) that runs each job as a
    pipeline task; ``stats`` (if given) counts ``tasks`` and ``computed``."""
    version = code_version()

    def run(jobs_list: list) -> dict:
        tasks = [
            Task(task_key(j.system, j.test, version), rank, "datasheet " + j.label, j.system, j.test)
            for j in jobs_list
        ]
        before = cache.puts
        recs = run_tasks(
            tasks,
            cache,
            backend=backend,
            jobs=jobs,
            scheduler=scheduler,
            progress=progress,
            min_parallel=min_parallel,
            label="datasheet",
        )
        if stats is not None:
            stats["tasks"] = stats.get("tasks", 0) + len(tasks)
            stats["computed"] = stats.get("computed", 0) + cache.puts - before
        out = {}
        for j, t in zip(jobs_list, tasks):
            rec = dict(recs[t.key])
            hf = rec.get("history_file")
            if j.kind != "sine" and hf:
                with np.load(cache.dir.parent / hf, allow_pickle=False) as data:
                    rec["history"] = history_from_frame({k: data[k] for k in data.files})
            rec["sim_s"] = float(j.test.duration)
            out[j.label] = rec
        return out

    return run


def system_of_row(study, row):
    """The full model of a design-table row (A_r0_mm2, d_mm, bender, x0_mm, x_max_mm)."""
    return system_from_study(
        study,
        A_r0=row["A_r0_mm2"] / F["mm2"],
        d=row["d_mm"] / F["mm"],
        bender=study.catalog[row["bender"]],
        x0=row["x0_mm"] / F["mm"],
        x_max=row["x_max_mm"] / F["mm"],
    )


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_") or "design"


def write_design_datasheet(
    study,
    system,
    out_dir,
    *,
    name: str = "",
    settings: DatasheetSettings | None = None,
    backend: str | None = None,
    jobs: int | None = None,
    scheduler: str | None = None,
    cache_dir=None,
    progress: bool | None = None,
    rank: int = 0,
    controller: dict | None = None,
) -> tuple[Datasheet, dict]:
    """Build the datasheet of ``system`` through the pipeline and write it into ``out_dir``
    (``datasheet.html``, ``datasheet.json``, one CSV per curve); return (datasheet, paths).
    ``controller`` (what the caller says of the gains it measured with) goes into the summary.
    The cache lives in ``cache_dir`` (default ``out_dir``). ``scheduler``: a dask scheduler
    address, used only as given (never read from the study file: dask runs pickled code)."""
    settings = settings or study.datasheet or DatasheetSettings()
    ex = study.execution
    cache = Cache(Path(cache_dir) if cache_dir is not None else Path(out_dir))
    stats: dict = {}
    backend, jobs = backend or ex.backend, jobs or ex.jobs
    # min_parallel 0: a datasheet's second round (the refinement points, a few dozen) reuses the
    # pool the first round started, so it goes parallel too
    runner = pipeline_runner(
        cache,
        backend=backend,
        jobs=jobs,
        scheduler=scheduler,
        progress=progress,
        min_parallel=0,
        rank=rank,
        stats=stats,
    )
    # the slower sweeps ahead only on a pool: serially they would cost their runs and save nothing
    ahead = backend != "serial" and jobs > 1
    with run_session(backend, jobs, scheduler):  # dask: the rounds on one client (a run's own, if any)
        ds = build_datasheet(
            system, settings.spec, runner, name=name, reference=settings.reference, sweeps_ahead=ahead
        )
    ds.summary["tasks"] = stats.get("tasks", 0)
    ds.summary["computed"] = stats.get("computed", 0)
    if controller is not None:
        ds.summary["controller"] = controller
    return ds, write_datasheet(ds, out_dir)


def datasheet_designs(study, final, confirmed) -> list[tuple[str, object]]:
    """(name, row) of the designs to write a datasheet for. ``designs = "recommended"``: the
    design the run recommends (the ``recommended`` column of labelled confirmation
    table), else the top confirmed design; ``"confirmed"``: every confirmed design of the sweep
    (reference designs, negative ranks, left out)."""
    if confirmed is None or not len(confirmed):
        return []
    rows = confirmed
    if "source" in rows:
        sweep = rows[rows["source"] == "sweep"]
        rows = sweep if len(sweep) else rows
    if study.datasheet.designs == "recommended":
        if "recommended" in rows and rows["recommended"].astype(bool).any():
            rows = rows[rows["recommended"].astype(bool)]
        rows = rows.head(1)
    out = []
    for _, row in rows.iterrows():
        name = f"rank {int(row['rank'])}: A_r0 {row['A_r0_mm2']:.4g} mm2, d {row['d_mm']:.4g} mm, {row['bender']}"
        out.append((name, row))
    return out


def _system(study, row, tasks):
    """The system the run confirmed the design with (its first task's: tuned gains when the
    study tunes), else the study's own gains."""
    for t in tasks or ():
        if t.rank == int(row["rank"]):
            return t.system
    return system_of_row(study, row)


def run_datasheets(
    study,
    final,
    confirmed,
    out_dir,
    *,
    backend: str,
    jobs: int,
    scheduler: str | None = None,
    progress: bool | None = None,
    tasks=None,
) -> dict:
    """Write ``datasheets/<design>/`` for each design of :func:`datasheet_designs` (cache shared
    with the run); return {"datasheet[:name]": html path}. With the run's ``tasks`` each design
    is measured with the controller it was confirmed with (tuned, when the study tunes); without
    them, with the study's [controller] gains."""
    files = {}
    for name, row in datasheet_designs(study, final, confirmed):
        sub = Path(out_dir) / "datasheets" / _slug(f"rank{int(row['rank'])}_{row['bender']}")
        _ds, paths = write_design_datasheet(
            study,
            _system(study, row, tasks),
            sub,
            name=name,
            backend=backend,
            jobs=jobs,
            scheduler=scheduler,
            cache_dir=out_dir,
            progress=progress,
            rank=int(row["rank"]),
        )
        files[f"datasheet {name}"] = paths["datasheet.html"]
    return files
