"""The requirement checks: each requirement in force against a confirmed design's metrics.

A design's status is ``pass`` only if every requirement was evaluated on a finite value and met;
``fail`` if any failed or could not be evaluated (a NaN: the set point never reached, never
settled); ``unchecked`` when no requirement is in force (never ``pass``); ``error`` when a
simulation failed.
"""

from __future__ import annotations

from explorer.inputs.study.requirements import FAILED, MET, NOT_REACHED

__all__ = ["design_verdicts", "design_status", "failed_requirements", "STATUS_ORDER"]

#: order of the confirmed designs by status (then by rank)
STATUS_ORDER = {"pass": 0, "fail": 1, "unchecked": 2, "error": 3}


def design_verdicts(metrics: dict, success: dict, requirements) -> list[dict]:
    """One verdict per requirement in force (each names its metric and test).

    ``metrics``: test label -> {metric: value}; ``success``: test label -> bool. Returns dicts
    ``requirement, metric, test, value, bound, verdict, detail, origin, reason``; ``verdict`` is
    ``met``, ``failed`` or ``not reached`` (a NaN or missing value; ``detail`` says what it
    means, or that the simulation failed).
    """
    out = []
    for r in requirements:
        value = metrics.get(r.test, {}).get(r.metric)
        if not success.get(r.test, False):
            verdict, detail = NOT_REACHED, "simulation failed"
        else:
            verdict, detail = r.verdict(value)
        out.append(
            {
                "requirement": r.name,
                "metric": r.metric,
                "test": r.test,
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
    reached``, ``hold_ripple_um_at_0.7mm: 44.6 not <= 20``."""
    return [f"{v['requirement']}: {v['detail']}" for v in verdicts if v["verdict"] in (FAILED, NOT_REACHED)]
