"""Exact optimal pilot-stage designs and the Pareto front of pilot flow against margins::

    inner.py      the convex (d, x0) problem of one A_r0 and one bender (cvxpy, DPP, compiled once)
    context.py    the bounds of one call, the compiled problems, closed forms along A_r0
    search.py     one case solved and polished; the exact outer search over A_r0 and benders
    explain.py    the sentences: why not better, why no design, what fails and by how much
    front.py      the public table of the front grid (pareto.csv)
    optimiser.py  optimise() and OptimiseResult

The ``[optimise]`` section itself is parsed in :mod:`explorer.inputs.study.optimise`; the command is
:mod:`explorer.cli.cmd_optimise`.
"""

from __future__ import annotations

import sys
import types

from explorer.analysis.optimise.context import inner_problem
from explorer.analysis.optimise.front import PARETO_COLUMNS
from explorer.analysis.optimise.inner import INNER_CONSTRAINTS, ElasticProblem, InnerProblem
from explorer.analysis.optimise.optimiser import OptimiseResult, optimise
from explorer.inputs.study.optimise import (
    OBJECTIVES,
    SOLVERS,
    OptimiseSpec,
    Requirements,
    parse_optimise_section,
    parse_requirements,
)

__all__ = [
    "optimise",
    "OptimiseResult",
    "OptimiseSpec",
    "Requirements",
    "parse_optimise_section",
    "parse_requirements",
    "OBJECTIVES",
    "SOLVERS",
    "PARETO_COLUMNS",
    "inner_problem",
    "InnerProblem",
    "ElasticProblem",
    "INNER_CONSTRAINTS",
]


class _CallableModule(types.ModuleType):
    """``explorer.optimise(study)`` calls :func:`optimise`: the package and the function share the
    name, and importing the package rebinds ``explorer.analysis.optimise`` to the package."""

    def __call__(self, *args, **kw):
        return optimise(*args, **kw)


sys.modules[__name__].__class__ = _CallableModule
