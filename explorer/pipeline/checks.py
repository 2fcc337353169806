"""The requirement checks: each requirement in force against a confirmed design's metrics.

Every repeat counts. A step test repeats its step (``[tests] step_repeats``); a requirement on a
step metric holds only if it holds on every repeat, the first (virgin) one included: it is
checked against the metric's worst repeat (``<metric>_worst``, worst in the metric's bad
direction, a NaN worst of all), and the verdict names that repeat ("repeat 2 of 3"). A
requirement on ``<metric>_first`` is checked against the first (virgin) step alone. A metric
with no bad direction (``Q_setpoint_lpm``, ``dp_hold_bar``), and every sine metric, is checked on
the value the test reports (a step's: its last repeat's).

A design's status is ``pass`` only if every requirement was evaluated on a finite value and met;
``fail`` if any failed or could not be evaluated (a NaN: the set point never reached, never
settled); ``unchecked`` when no requirement is in force (never ``pass``); ``error`` when a
simulation failed.
"""

from __future__ import annotations

import math

from explorer.inputs.study.requirements import FAILED, MET, NOT_REACHED
from explorer.inputs.study.tests import FIRST_SUFFIX, WORST_REPEAT_SUFFIX, WORST_SUFFIX

__all__ = [
    "design_verdicts",
    "design_status",
    "failed_requirements",
    "checked_value",
    "checked_metric",
    "STATUS_ORDER",
]

#: order of the confirmed designs by status (then by rank)
STATUS_ORDER = {"pass": 0, "fail": 1, "unchecked": 2, "error": 3}


def checked_metric(metric: str, reported) -> str:
    """The column a requirement on ``metric`` is checked against, among the names ``reported``
    by its test: ``<base>_worst`` where the test reports it (a step metric with a bad direction,
    for ``<base>`` and ``<base>_worst``), else ``metric`` itself (``<base>_first``: the virgin
    step; a sine metric; a step metric with no bad direction)."""
    if metric.endswith(FIRST_SUFFIX):
        return metric
    base = metric[: -len(WORST_SUFFIX)] if metric.endswith(WORST_SUFFIX) else metric
    worst = base + WORST_SUFFIX
    return worst if worst in reported else metric


def _repeat_of(metrics: dict, column: str, value):
    """(repeat, repeats) of the value checked: 1-based repeat number (None when it is not a
    step's) and the number of repeats (None for a sine)."""
    n = _whole(metrics.get("repeats"))
    if column.endswith(FIRST_SUFFIX):
        return 1, n
    if column.endswith(WORST_SUFFIX):
        base = column[: -len(WORST_SUFFIX)]
        k = metrics.get(base + WORST_REPEAT_SUFFIX)
        if k is None:  # a record without the repeat's number: the first or the last where it is theirs
            same = [
                i
                for i, v in ((1, metrics.get(base + FIRST_SUFFIX)), (n, metrics.get(base)))
                if i is not None and _same(v, value)
            ]
            k = same[-1] if same else None
        return _whole(k), n
    return n, n


def _whole(v):
    """A repeat number or count as an int (records read back may hold 3.0); None when absent."""
    try:
        v = float(v)
    except (TypeError, ValueError):
        return None
    return int(v) if math.isfinite(v) else None


def _same(a, b) -> bool:
    try:
        a, b = float(a), float(b)
    except (TypeError, ValueError):
        return False
    return a == b or (math.isnan(a) and math.isnan(b))


def checked_value(metrics: dict, metric: str):
    """(value, repeat, repeats) a requirement on ``metric`` is checked against in one test's
    ``metrics`` (:func:`checked_metric`); repeat and repeats None where they do not apply."""
    column = checked_metric(metric, metrics)
    value = metrics.get(column)
    repeat, n = _repeat_of(metrics, column, value)
    return value, repeat, n


def _repeat_text(repeat, n) -> str:
    if repeat is None or n is None or n <= 1:
        return ""
    return f" (repeat {repeat} of {n}{', the virgin step' if repeat == 1 else ''})"


def design_verdicts(metrics: dict, success: dict, requirements) -> list[dict]:
    """One verdict per requirement in force (each names its metric and test).

    ``metrics``: test label -> {metric: value}; ``success``: test label -> bool. Returns dicts
    ``requirement, metric, test, repeat, value, bound, verdict, detail, origin, reason``;
    ``value`` is the one checked (the worst repeat's for a step metric, :func:`checked_value`)
    and ``repeat`` the repeat it comes from (1 the virgin step; None for a sine); ``verdict`` is
    ``met``, ``failed`` or ``not reached`` (a NaN or missing value; ``detail`` says what it
    means, or that the simulation failed, and names the repeat that failed).
    """
    out = []
    for r in requirements:
        value, repeat, n = checked_value(metrics.get(r.test, {}), r.metric)
        if not success.get(r.test, False):
            verdict, detail = NOT_REACHED, "simulation failed"
            repeat = None
        else:
            verdict, detail = r.verdict(value)
            if verdict != MET:
                detail += _repeat_text(repeat, n)
        out.append(
            {
                "requirement": r.name,
                "metric": r.metric,
                "test": r.test,
                "repeat": repeat,
                "value": value,
                "bound": r.bound(),
                "verdict": verdict,
                "detail": detail,
                "origin": r.origin,
                "reason": r.reason,
            }
        )
    return out


def design_status(success: bool, verdicts: list[dict]) -> str:
    """``error`` (a simulation failed), ``unchecked`` (no requirement), ``pass`` (every one met on a
    finite value) or ``fail``."""
    if not success:
        return "error"
    if not verdicts:
        return "unchecked"
    return "pass" if all(v["verdict"] == MET for v in verdicts) else "fail"


def failed_requirements(verdicts: list[dict]) -> list[str]:
    """The requirements not met, one phrase each: ``rise_time_ms_at_0.3mm: set point never
    reached (repeat 1 of 3, the virgin step)``, ``hold_ripple_um_at_0.7mm: 44.6 not <= 20
    (repeat 2 of 3)``."""
    return [f"{v['requirement']}: {v['detail']}" for v in verdicts if v["verdict"] in (FAILED, NOT_REACHED)]
