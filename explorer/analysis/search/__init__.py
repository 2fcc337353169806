"""The closed-loop search of the confirmation: rounds of distinct designs through the full model,
a surrogate of its outcomes that picks the next round, and the answer (a design that meets the
requirements, or the nearest miss and the computed trade-offs).

* :mod:`.outcomes`: what the full model said about one design (:class:`Outcome`), the margins;
* :mod:`.surrogate`: the model of the outcomes (scikit-learn: Gaussian processes or trees);
* :mod:`.loop`: :func:`run_search`, the rounds, the stop;
* :mod:`.tradeoffs`: :func:`answer`, :func:`attach_answer`, :func:`exit_status`.
"""

from __future__ import annotations

from explorer.analysis.search.loop import Round, SearchResult, run_search
from explorer.analysis.search.outcomes import Outcome, failed_outcome, outcome_from_runs, requirement_margin
from explorer.analysis.search.tradeoffs import (
    MEETS,
    NO_DESIGN_MEETS,
    YieldModel,
    answer,
    attach_answer,
    exit_status,
    relax_requirement,
    relaxed_requirements,
)

__all__ = [
    "Outcome",
    "outcome_from_runs",
    "failed_outcome",
    "requirement_margin",
    "Round",
    "SearchResult",
    "run_search",
    "answer",
    "attach_answer",
    "exit_status",
    "relax_requirement",
    "relaxed_requirements",
    "YieldModel",
    "MEETS",
    "NO_DESIGN_MEETS",
]
