"""The confirmation table: the simplified model's columns and the full model's metrics of each
confirmed design side by side, with its verdict against every requirement in force, and the
final ranking with the confirmed designs first.

Every repeat counts: a step requirement is checked against the worst repeat of its step test
(:mod:`explorer.pipeline.checks`); ``requirements.csv`` gives the value checked and the
``repeat`` it comes from (1 = the virgin step; empty for a sine), and a failure's ``detail``
names it ("24.1 not <= 10 (repeat 2 of 3)").

Status of a confirmed design (``confirmed_status``): ``pass`` only if every requirement in force
was evaluated on a finite value and met; ``fail`` if one failed or could not be evaluated (a NaN:
"rise_time_ms_at_0.3mm: set point never reached"); ``unchecked`` when no requirement is in force;
``error`` when a simulation failed.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from explorer.pipeline.checks import STATUS_ORDER, design_status, design_verdicts, failed_requirements
from explorer.pipeline.robustness import REFERENCE_SOURCE
from explorer.pipeline.tasks import OPTIMUM_RANK, Task

__all__ = ["confirm", "confirm_verdicts", "final_ranking", "design_source", "VERDICT_COLUMNS"]

#: columns of requirements.csv (one row per confirmed design, requirement and test)
VERDICT_COLUMNS = [
    "rank",
    "source",
    "bender",
    "requirement",
    "metric",
    "test",
    "repeat",
    "value",
    "bound",
    "verdict",
    "detail",
    "origin",
    "reason",
]


def _by_rank(tasks: list[Task]) -> dict[int, list[Task]]:
    out: dict[int, list[Task]] = {}
    for t in tasks:
        out.setdefault(t.rank, []).append(t)
    return out


def design_source(rank: int, optimum: dict | None = None) -> str:
    """Where a confirmed design comes from, the same in confirmed.csv and requirements.csv:
    ``optimiser`` (rank :data:`OPTIMUM_RANK`), ``reference`` (a study's ``[[reference_designs]]``:
    negative ranks) or ``sweep``."""
    if rank == OPTIMUM_RANK and optimum is not None:
        return "optimiser"
    return REFERENCE_SOURCE if rank < 0 else "sweep"


def bracket_rounded(upper: float, lower: float) -> tuple[float, float]:
    """The threshold's bisection bracket [lower, upper] [um], both rounded to the decade of its
    width (54.06227418 of the bracket 51.5-54.06 is 54: the bisection knows no more digits);
    NaNs as they are."""
    try:
        upper, lower = float(upper), float(lower)
    except (TypeError, ValueError):
        return upper, lower
    width = upper - lower
    if not (np.isfinite(upper) and np.isfinite(lower)) or not width > 0:
        return upper, lower
    step = 10.0 ** np.floor(np.log10(width))
    return float(np.round(upper / step) * step), float(np.round(lower / step) * step)


def _record(results: dict, t: Task) -> dict:
    return results.get(t.key) or {"success": False, "message": "not run", "metrics": {}}


def _design_verdicts(results: dict, ts: list[Task], requirements) -> list[dict]:
    metrics = {t.label: _record(results, t).get("metrics", {}) for t in ts}
    success = {t.label: bool(_record(results, t).get("success")) for t in ts}
    return design_verdicts(metrics, success, requirements)


def confirm(
    ranked,
    results: dict,
    tasks: list[Task],
    requirements=(),
    optimum: dict | None = None,
    thresholds: dict | None = None,
):
    """One row per confirmed design: the simplified columns and the transient metrics side by side
    (``<metric>_at_<test>``, the step metrics those of the last repeat, ``<metric>_first_at_<test>``
    the virgin step's, ``<metric>_worst_at_<test>`` the worst repeat's), success, failures, the
    threshold (``thresholds``: rank -> record with ``threshold_um``), and the verdicts:
    ``confirmed_status``, ``requirements_pass``, ``n_requirements``, ``n_met``,
    ``requirements_met``, ``failed_requirements`` (each failure with its value or what its NaN
    means) and ``failed_metrics`` (the metrics failed, each once). ``requirements``: the requirements in force, one per (metric, test)
    (:func:`explorer.inputs.study.requirements.study_requirements`). ``optimum`` (the optimiser's record)
    is the design of the tasks of rank :data:`OPTIMUM_RANK`."""
    rows = [
        _confirmed_row(rank, ts, ranked, results, requirements, optimum, thresholds)
        for rank, ts in _by_rank(tasks).items()
    ]
    table = pd.DataFrame(rows)
    if len(table):
        status = table.pop("confirmed_status")
        table.insert(0, "confirmed_status", status)
        key = status.map(STATUS_ORDER)
        table = table.assign(_s=key).sort_values(["_s", "rank"], kind="stable").drop(columns="_s")
        table = table.reset_index(drop=True)
    return table


#: the simplified model's columns of a confirmed row
_DESIGN_COLUMNS = (
    "bender",
    "A_r0_mm2",
    "d_mm",
    "x0_mm",
    "x_max_mm",
    "qvr_max_lpm",
    "stroke_margin_um",
    "force_margin_N",
    "q_null_lpm",
    "pareto_rank",
)


def _confirmed_row(rank, ts, ranked, results, requirements, optimum, thresholds) -> dict:
    """One design's row of :func:`confirm`: its design columns, every test's metrics, the
    threshold and the verdicts."""
    source = design_source(rank, optimum)
    if source == "optimiser":
        base = {**optimum, "pareto_rank": 1}
    else:
        base = ranked[ranked["rank"] == rank].iloc[0].to_dict()
    row = {"rank": rank, "source": source, **{c: base[c] for c in _DESIGN_COLUMNS}}
    failures, ok = [], True
    for t in ts:
        rec = _record(results, t)
        for name, value in rec.get("metrics", {}).items():
            row[f"{name}_at_{t.label}"] = value
        row[f"success_at_{t.label}"] = bool(rec.get("success"))
        row[f"history_at_{t.label}"] = rec.get("history_file", "")
        if not rec.get("success"):
            ok = False
            failures.append(f"{t.label}: {rec.get('message', '')}")
    if thresholds is not None:
        th = thresholds.get(rank) or {}
        row["threshold_um"], row["threshold_lower_um"] = bracket_rounded(
            th.get("threshold_um", np.nan), th.get("threshold_lower_um", np.nan)
        )
    row["success"] = ok
    row["failures"] = "; ".join(failures)
    row.update(_verdict_columns(ok, _design_verdicts(results, ts, requirements)))
    return row


def _verdict_columns(ok: bool, verdicts: list[dict]) -> dict:
    """The verdict columns of a confirmed row: status, counts, what was met and what failed."""
    status = design_status(ok, verdicts)
    return {
        "confirmed_status": status,
        "requirements_pass": status == "pass",
        "n_requirements": len(verdicts),
        "n_met": sum(1 for v in verdicts if v["verdict"] == "met"),
        "requirements_met": "; ".join(v["requirement"] for v in verdicts if v["verdict"] == "met"),
        "failed_requirements": "; ".join(failed_requirements(verdicts)),
        # the metrics failed, each once (a console-width summary of failed_requirements)
        "failed_metrics": " ".join(dict.fromkeys(v["metric"] for v in verdicts if v["verdict"] != "met")),
    }


def confirm_verdicts(
    ranked, results: dict, tasks: list[Task], requirements=(), optimum: dict | None = None
) -> pd.DataFrame:
    """``requirements.csv``: one row per confirmed design, requirement and test (columns
    :data:`VERDICT_COLUMNS`), in the order of the requirements in force."""
    rows = []
    for rank, ts in _by_rank(tasks).items():
        source = design_source(rank, optimum)
        bender = (
            optimum["bender"] if source == "optimiser" else ranked[ranked["rank"] == rank].iloc[0]["bender"]
        )
        for v in _design_verdicts(results, ts, requirements):
            rows.append({"rank": rank, "source": source, "bender": bender, **v})
    out = pd.DataFrame(rows, columns=VERDICT_COLUMNS)
    out["repeat"] = out["repeat"].astype("Int64")  # a whole number, empty for a sine
    return out


def final_ranking(ranked, confirmed):
    """The ranked table with confirmed designs first (passing, then failing requirements, then
    unchecked, then failed simulations), the rest in their simplified order; a ``confirmed``
    column says which."""
    if confirmed is None or not len(confirmed):
        return ranked.assign(confirmed="")
    status = dict(zip(confirmed["rank"], confirmed["confirmed_status"]))
    col = ranked["rank"].map(status).fillna("")
    key = col.map(lambda s: STATUS_ORDER.get(s, len(STATUS_ORDER)))
    out = ranked.assign(confirmed=col, _k=key).sort_values(["_k", "rank"], kind="stable").drop(columns="_k")
    return out.reset_index(drop=True)
