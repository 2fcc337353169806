"""One design's tests in the full model for the page's Simulate button: the study's ``[tests]``
with the design's controller (tuned as ``explorer run`` tunes it when ``[tuning] mode =
"auto"``), each run read from or stored in the workspace's cache by the content keys of
``explorer run`` (:func:`explorer.pipeline.tasks.design_tasks`, :func:`explorer.pipeline.controllers.tune_tasks`,
:class:`explorer.pipeline.cache.Cache`), so that a design simulated before answers at once.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

import explorer
from explorer.core.errors import StudyError

__all__ = ["run_design_tests", "LIVE_DIR", "HISTORY_POINTS"]

#: the workspace folder of the page's simulations (a results folder's ``cache/`` and ``histories/``)
LIVE_DIR = "live"

#: samples of each time history sent to the page
HISTORY_POINTS = 800


def _requirements_of(reqs, label: str, kind_metrics: dict) -> list[dict]:
    out = []
    for r in reqs:
        if r.test not in (None, label) or r.metric not in kind_metrics:
            continue
        verdict, detail = r.verdict(kind_metrics.get(r.metric))
        out.append(
            {
                "requirement": r.text().replace(f"_at_{label}", ""),
                "verdict": verdict,
                "detail": detail,
                "min": r.min,
                "max": r.max,
                "metric": r.metric,
            }
        )
    return out


def _history(cache_dir: Path, rec: dict) -> dict | None:
    from explorer.pipeline.cache import load_history

    hf = rec.get("history_file")
    if not hf:
        return None
    try:
        frame = load_history(cache_dir.parent / hf)
    except (OSError, ValueError):
        return None
    n = len(frame)
    idx = np.unique(np.linspace(0, n - 1, min(n, HISTORY_POINTS)).astype(int)) if n else []
    return {c: frame[c].to_numpy()[idx].tolist() for c in ("t_ms", "X_mm", "X_ref_mm") if c in frame}


def run_design_tests(study, des, workspace, state: dict) -> dict:
    """Run (or read from the cache) every test of ``study``'s ``[tests]`` for the design ``des``
    (:class:`explorer.Design`); ``state`` gets ``stage``, ``done`` and ``total`` as it goes.
    Returns ``tests`` (label, kind, success, metrics, requirements met or not, the spool's
    time history), ``controller`` and ``cached`` (how many runs came from the cache)."""
    from explorer.inputs.study.requirements import study_requirements
    from explorer.inputs.study.tests import resolve_tests
    from explorer.pipeline.cache import Cache
    from explorer.pipeline.controllers import tune_tasks
    from explorer.pipeline.tasks import code_version, design_tasks, simulate_task

    tests = resolve_tests(study)
    reqs = study_requirements(study, tests)
    rec = explorer.evaluate(study, A_r0=des.A_r0, d=des.d, bender=des.bender, x0=des.x0)
    if rec.get("x_max_mm") is None:
        raise StudyError(f"{des.label}: no operating point (p_r <= p_T): nothing to simulate")
    tasks = design_tasks(study, 1, rec, tests, code_version())
    cache = Cache(Path(workspace) / LIVE_DIR)
    state.update(total=len(tasks), done=0)
    controller = "fixed: the study's [controller]"
    if study.tuning.auto:
        state["stage"] = "tuning the controller (cached once done)"
        tasks, tuned = tune_tasks(study, tasks, tests, reqs, cache)
        t = tuned.get(1) or {}
        controller = (
            "tuned for this design"
            if t.get("success")
            else f"the study's (tuning failed: {t.get('message', '')})"
        )
    out, cached = [], 0
    for i, task in enumerate(tasks):
        r = cache.get(task.key)
        if r is None:
            state["stage"] = f"simulating {task.label} ({i + 1} of {len(tasks)})"
            r = cache.put(
                task.key,
                simulate_task(task.system, task.test),
                {"rank": 1, "test": task.label, "design": des.label},
            )
        else:
            cached += 1
        metrics = r.get("metrics") or {}
        out.append(
            {
                "label": task.label,
                "kind": task.test.kind,
                "success": bool(r.get("success")),
                "message": r.get("message", ""),
                "metrics": metrics,
                "requirements": _requirements_of(reqs, task.label, metrics),
                "history": _history(cache.dir, r),
                "step_mm": getattr(task.test, "step", None) and task.test.step * 1e3,
            }
        )
        state["done"] = i + 1
    return {"tests": out, "controller": controller, "cached": cached, "label": des.label, "record": rec}
