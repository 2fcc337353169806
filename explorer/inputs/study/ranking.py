"""Section ``[ranking]``: how many designs the full model confirms and the ranked table keeps;
with tolerances, the yield a design must reach (``min_yield``) and how far apart the
confirmed designs must be (``min_separation``, see :mod:`explorer.analysis.robust.selection`)."""

from __future__ import annotations

from dataclasses import dataclass

from explorer.core.errors import StudyError
from explorer.inputs.study._section import Section, check_table, nearest

__all__ = ["Ranking", "parse_ranking", "SECTION", "DEFAULT_MIN_YIELD"]

#: min_yield of the robust ranking when the study gives none: 99 % of valves built meet every
#: constraint
DEFAULT_MIN_YIELD = 0.99


@dataclass(frozen=True)
class Ranking:
    """Section ``[ranking]``."""

    top_k: int = 10
    keep: int = 50000
    #: the fraction of valves built to the [tolerances] that must meet every constraint; given in
    #: the study it is a requirement of the run (exit status 5 when no design reaches it), left
    #: out the ranking uses :data:`DEFAULT_MIN_YIELD` and only warns
    min_yield: float | None = None
    #: distance in normalised (A_r0, d, x0, bender) space below which two designs are the same
    #: for the confirmation budget (0.05: 5 % of the design range; another bender counts 1)
    min_separation: float = 0.05

    @property
    def yield_target(self) -> float:
        """The min_yield the robust ranking uses (the study's, else :data:`DEFAULT_MIN_YIELD`)."""
        return DEFAULT_MIN_YIELD if self.min_yield is None else self.min_yield


def parse_ranking(table, where: str) -> Ranking:
    table = check_table(where, "ranking", table)
    out = {}
    for k, v in table.items():
        if k in ("min_yield", "min_separation"):
            if (
                not isinstance(v, (int, float))
                or isinstance(v, bool)
                or not (0 < v <= 1 if k == "min_yield" else 0 < v <= 2)
            ):
                raise StudyError(
                    f"{where} [ranking].{k}: {v!r} must be a number in "
                    + ("(0, 1]" if k == "min_yield" else "(0, 2]")
                )
            out[k] = float(v)
            continue
        if k not in ("top_k", "keep"):
            keys = ("top_k", "keep", "min_yield", "min_separation")
            raise StudyError(f"{where} [ranking]: unknown key {k!r}{nearest(k, keys)}")
        if not isinstance(v, int) or isinstance(v, bool) or v < 1:
            raise StudyError(f"{where} [ranking].{k}: {v!r} must be a whole number >= 1")
        out[k] = v
    return Ranking(**out)


def _schema() -> dict:
    return {
        "type": "object",
        "title": "[ranking]",
        "additionalProperties": False,
        "properties": {
            "top_k": {
                "type": "integer",
                "minimum": 1,
                "default": 10,
                "description": "designs confirmed with the full transient model",
            },
            "keep": {
                "type": "integer",
                "minimum": 1,
                "default": 50000,
                "description": "rows of the ranked table",
            },
            "min_yield": {
                "type": "number",
                "exclusiveMinimum": 0,
                "maximum": 1,
                "default": 0.99,
                "description": "yield a recommended design must reach under [tolerances]; given, "
                "a requirement of the run (exit status 5 when unmet)",
            },
            "min_separation": {
                "type": "number",
                "exclusiveMinimum": 0,
                "maximum": 2,
                "default": 0.05,
                "description": "least distance between confirmed designs, normalised "
                "(A_r0, d, x0, bender) space",
            },
        },
    }


SECTION = Section(
    "ranking",
    lambda t, ctx: parse_ranking(t, ctx.where),
    Ranking,
    lambda r: {
        "top_k": r.top_k,
        "keep": r.keep,
        "min_separation": r.min_separation,
        **({} if r.min_yield is None else {"min_yield": r.min_yield}),
    },
    _schema,
)
