"""Errors a user can cause and fix: each names the file, the field, the value and what is allowed."""

from __future__ import annotations

__all__ = [
    "ExplorerError",
    "StudyError",
    "CatalogError",
    "UnitError",
    "StudyWarning",
    "NoFeasibleDesign",
    "EXIT_OK",
    "EXIT_USER_ERROR",
    "EXIT_SIMULATIONS_FAILED",
    "EXIT_NO_FEASIBLE_DESIGN",
    "EXIT_INTERRUPTED",
    "EXIT_YIELD_NOT_MET",
    "NUMERICAL_FAILURES",
    "EXIT_NO_DESIGN_MEETS",
]

#: the exceptions a model run may raise because of the numbers it was given: overflow and
#: division by zero (ArithmeticError), and ValueError, which numpy's LinAlgError (a singular
#: Newton matrix) derives from and which scipy's integrators raise for a non-finite state. A run
#: that raises one of these is a failed result (its row says why); any other exception is a bug.
NUMERICAL_FAILURES = (ArithmeticError, ValueError)

# Exit statuses of the command line (documented in docs/running.md, "Exit statuses"); every command
# returns one of these, never a bare number.
#: the command did what was asked
EXIT_OK = 0
#: a user's mistake (study, catalog, option, missing file): one line naming what is wrong
EXIT_USER_ERROR = 2
#: the run completed but some full-model simulations failed (their rows say why)
EXIT_SIMULATIONS_FAILED = 3
#: the study is valid but no design of its design space is feasible (the message and the report
#: carry the optimiser's diagnosis; no ranking is claimed)
EXIT_NO_FEASIBLE_DESIGN = 4
#: the run completed, designs are feasible, but none meets [ranking] min_yield under the study's
#: [tolerances]: the highest-yield design is recommended with a warning naming the tolerance and
#: the constraint that prevent it (recommendation.json, the report's first section)
EXIT_YIELD_NOT_MET = 5
#: the run completed (no simulation failed), but no design meets the requirements: none passes
#: every requirement on every repeat, at nominal and across the [unknowns] band, with a yield of
#: at least [ranking] min_yield. recommendation.json has status "no design meets", the nearest
#: miss and the computed trade-offs (explorer.analysis.search.tradeoffs); the last line says so
EXIT_NO_DESIGN_MEETS = 6
#: stopped by Ctrl-C (128 + SIGINT, the shell's convention)
EXIT_INTERRUPTED = 130


class ExplorerError(Exception):
    """Base of the errors the command line reports as one line, without a traceback."""


class StudyError(ExplorerError, ValueError):
    """A study file (or a value given for one) is wrong."""


class UnitError(StudyError):
    """A quantity has no unit, an unknown unit or the wrong dimension."""


class StudyWarning(UserWarning):
    """A study value that is allowed but far from any valve's (a unit typed wrong): the command
    line prints it as one line naming the value."""


class CatalogError(ExplorerError, KeyError):
    """A bender catalog is malformed, or a bender name is unknown."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class NoFeasibleDesign(ExplorerError):
    """The study is valid but none of its designs meets every constraint. The message says which
    constraints rule the design space out (and, when the optimiser ran, its diagnosis, e.g. the
    smallest A_r0 with an operating point); the command line exits with
    :data:`EXIT_NO_FEASIBLE_DESIGN`."""
