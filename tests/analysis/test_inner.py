"""The inner convex problem of the optimiser (explorer.analysis.optimise.inner): DPP."""

from __future__ import annotations

from explorer.analysis.optimise import OBJECTIVES, inner_problem
from explorer.analysis.optimise.inner import ElasticProblem


def test_dpp_holds_for_every_objective():
    for obj in OBJECTIVES:
        assert inner_problem(obj).is_dpp(), obj
    assert ElasticProblem().is_dpp()
