"""Why a valid study has no feasible design: one sentence from the sweep's violation counts (and
the optimiser's own diagnosis when it ran), for the command line's message and the report.

A study whose every design violates a constraint is not a user's mistake in the file (it loads
and runs), so the command line exits with :data:`explorer.core.errors.EXIT_NO_FEASIBLE_DESIGN` and says
what rules the design space out, e.g. "A_r0 must exceed 0.06358 mm²" when no A_r0 of the space
gives the pilot a real operating point (p_r > p_T, eqs 27-29).
"""

from __future__ import annotations

import math

from explorer.core.units import DISPLAY_FACTOR
from explorer.physics.constraints import CONSTRAINT_MEANING

__all__ = ["no_feasible_diagnosis", "CONSTRAINT_WORDS"]

#: what each constraint means, in the message (one wording, explorer.physics.constraints)
CONSTRAINT_WORDS = CONSTRAINT_MEANING


def no_feasible_diagnosis(result, optimum=None) -> str:
    """One sentence: which constraints rule the design space of ``result`` (a
    :class:`explorer.analysis.survey.study_survey.StudyResult` with no feasible design) out, and how far; with the
    optimiser's message when ``optimum`` (an :class:`explorer.analysis.optimise.OptimiseResult`) found no
    design either."""
    study = result.study
    s = result.summary()
    n = max(int(s["points"]), 1)
    counts = {k: int(v) for k, v in s["violations"].items()}
    everywhere = [k for k, v in counts.items() if v >= n]
    parts = []
    if everywhere:
        parts.append("every design violates " + "; ".join(CONSTRAINT_WORDS.get(k, k) for k in everywhere))
    else:
        worst = sorted(((v, k) for k, v in counts.items() if v), reverse=True)[:2]
        parts.append(
            "violated most: "
            + "; ".join(
                f"{CONSTRAINT_WORDS.get(k, k)} by {100 * v / n:.0f} % of the designs" for v, k in worst
            )
        )
    opt_msg = ""
    if optimum is not None and not getattr(optimum, "feasible", True):
        opt_msg = str((getattr(optimum, "optimum", None) or {}).get("message", "")).strip()
    if "operating_point" in everywhere and "A_r0 must exceed" not in opt_msg:
        a_min = study.stage().A_r0_min * DISPLAY_FACTOR["mm2"]  # NaN: no A_r0 at all, said in words
        a_max = study.design_space.A_r0.max * DISPLAY_FACTOR["mm2"]
        if math.isfinite(a_min):
            parts.append(f"A_r0 must exceed {a_min:.4g} mm² (the design space goes up to {a_max:.4g} mm²)")
        else:
            parts.append(
                "no A_r0 gives an operating point: the main stage (velocity, damping, flow force, "
                "spool end area) needs more pressure than p_S - p_T"
            )
    if opt_msg:
        parts.append(f"optimiser: {opt_msg}")
    return (
        f"no feasible design among the {s['points']} design points of study {study.name!r}: "
        + "; ".join(parts)
        + "; widen the design space or relax a constraint"
    )
